"""Mission validation as a CI system reads it: each scenario's checks and flight figures as
test cases against their limits, written as JUnit XML, a GitHub step summary and GitHub
annotations, and a comparison with a previous batch.json (the baseline).

Plain data in (batch.json's rows, validation.json's figures), text out; the CLI writes the
files. A row is what `uavplan batch` stores per scenario in batch.json; `uavplan validate`
builds the same row for its one mission (`validation_row`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal
from xml.etree import ElementTree as ET

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from mission_planner.errors import UserError
from mission_planner.limits import MAX_BASELINE_SCENARIOS, numbers_are_numbers
from mission_planner.mission.documents import ValidationDocument, parse_validation
from mission_planner.path.flyable import QUANTITIES

# -- the baseline tolerances (docs/ci.md) --------------------------------------------------
# The legs' cross-track errors depend on the plan and the simulated air: a figure worse than
# the baseline's by more than this fraction, and by more than CROSS_TRACK_SLACK_M (a few
# metres of noise on a near-perfect track are no regression), fails.
CROSS_TRACK_TOLERANCE = 0.20
CROSS_TRACK_SLACK_M = 1.0
# Any second more in a threat or a zone (or outside an inclusion zone), any fence breach
# more, is a regression: the baseline's figure is the limit.
FAILED_FLIGHTS_SHOWN = 3


@dataclass(frozen=True, kw_only=True)
class Case:
    """One test case: a check or a flight figure of one scenario against its limit."""

    name: str
    value: float | None = None
    limit: float | None = None
    unit: str = ""
    sense: Literal["max", "min", ""] = ""  # the value may be at most / at least the limit
    failure: str | None = None  # what a person needs to know, when it failed
    error: str | None = None  # the scenario could not be planned or flown (raised)
    skipped: str | None = None
    anchor: str = ""  # where in the scenario file it comes from: "threats[2]", "vehicle.min_agl_m"

    @property
    def passed(self) -> bool:
        return self.failure is None and self.error is None


@dataclass(frozen=True, kw_only=True)
class Suite:
    """One scenario's test cases."""

    name: str
    scenario_file: str
    cases: tuple[Case, ...] = field(default_factory=tuple)

    @property
    def failures(self) -> tuple[Case, ...]:
        return tuple(c for c in self.cases if c.failure is not None)

    @property
    def errors(self) -> tuple[Case, ...]:
        return tuple(c for c in self.cases if c.error is not None)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)


# -- batch.json's row: the checks and the flight ------------------------------------------


def check_groups(checks: Iterable[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    """plan.json's checks grouped by kind and quantity (one test case each): the worst
    entry against its limit and every failing entry. Notes are left out: they never fail
    a plan."""
    groups: dict[tuple[str, str], dict[str, Any]] = {}
    margins: dict[tuple[str, str], float] = {}  # the worst entry's, how far inside its limit
    for c in checks or ():
        if c.get("severity", "check") != "check":
            continue
        key = (str(c["kind"]), str(c["quantity"]))
        sense = QUANTITIES.get(key[1], ("", "max"))[1]
        margin = (c["limit"] - c["value"]) if sense == "max" else (c["value"] - c["limit"])
        g = groups.setdefault(
            key,
            {
                "kind": key[0],
                "quantity": key[1],
                "unit": c.get("unit", ""),
                "sense": sense,
                "entries": 0,
                "worst": None,
                "failed": [],
            },
        )
        g["entries"] += 1
        if key not in margins or margin < margins[key]:
            g["worst"] = {"index": c["index"], "value": c["value"], "limit": c["limit"]}
            margins[key] = margin
        if not c["passed"]:
            failed = {"index": c["index"], "value": c["value"], "limit": c["limit"]}
            if c.get("threat") is not None:
                failed["threat"] = c["threat"]
            g["failed"].append(failed)
    return list(groups.values())


def flight_block(validation: ValidationDocument) -> dict[str, Any]:
    """batch.json's `validation` block of one scenario from its validation.json document
    (with its `monte_carlo` block when there is one)."""
    v = validation
    out: dict[str, Any] = {
        "passed": v.passed,
        "cross_track_p95_m": v.cross_track_error_m.p95,
        "cross_track_max_m": v.cross_track_error_m.max,
        "min_agl_m": v.min_agl_m,
        "required_min_agl_m": v.required_min_agl_m,
        "seconds_inside_threats": v.threat_exposure.seconds_inside,
        "threats_entered": sorted({k for p in v.phases for k in p.threats_entered}),
        "seconds_inside_zones": v.zone_exposure.seconds_inside,
        "zones_entered": list(v.zone_exposure.zones_entered),
        "fence_breaches": v.fence_breaches,
        "waypoints_reached": v.waypoints_reached,
        "waypoints_total": v.waypoints_total,
        "completed": v.completed,
        "crash": None if v.crash is None else v.crash.what,
        "failures": list(v.failures),
    }
    mc = v.monte_carlo
    if mc is not None:
        failed = mc.rates.failed
        out["monte_carlo"] = {
            "flights": mc.flights,
            "failed": failed.count,
            "confidence": mc.confidence,
            "failure_upper_bound": failed.upper_bound,
            "failures": [
                f"flight {f.index}: {'; '.join(f.failures)}" for f in mc.per_flight if not f.passed
            ][:FAILED_FLIGHTS_SHOWN],
        }
    return out


def monte_carlo_passed(block: Mapping[str, Any] | None, max_failure_rate: float | None) -> bool:
    """Without a rate, every Monte-Carlo flight must pass; with one, the failure rate's upper
    confidence bound must not be above it."""
    if block is None:
        return True
    if max_failure_rate is None:
        return int(block["failed"]) == 0
    return float(block["failure_upper_bound"]) <= max_failure_rate


def validation_row(
    name: str,
    scenario_name: str,
    scenario_file: str,
    validation: ValidationDocument,
    *,
    max_failure_rate: float | None = None,
) -> dict[str, Any]:
    """`uavplan validate`'s one mission as a batch.json row (no plan, so no checks)."""
    block = flight_block(validation)
    ok = bool(block["passed"]) and monte_carlo_passed(block.get("monte_carlo"), max_failure_rate)
    return {
        "name": name,
        "scenario": scenario_name,
        "scenario_file": scenario_file,
        "error": None,
        "feasible": None,
        "flyable": True,
        "validation": block,
        "ok": ok,
    }


# -- the test cases ------------------------------------------------------------------------


def _fmt(value: float | None, unit: str = "", digits: int = 1) -> str:
    """A figure for people: a rate ("1") in per cent, a count ("") whole."""
    if value is None or not math.isfinite(value):
        return "-"
    if unit == "1":
        return f"{100 * value:.{digits}f}%"
    if unit == "" and float(value).is_integer():
        return f"{int(value)}"
    text = f"{value:.{digits}f}"
    return f"{text} {unit}" if unit and unit != "1" else text


def _check_anchor(quantity: str, threat: int | None) -> str:
    if "threat" in quantity:
        return f"threats[{threat}]" if threat is not None else "threats"
    if "zone" in quantity:
        return "zones"
    if "agl" in quantity or "terrain" in quantity:
        return "vehicle.min_agl_m"
    if quantity.startswith(("takeoff", "loiter", "rtl", "land")):
        return "mission"
    return "vehicle"


def check_cases(groups: Sequence[Mapping[str, Any]]) -> list[Case]:
    out = []
    for g in groups:
        unit, sense = g["unit"], g["sense"]
        worst = g["worst"] or {}
        word = "at most" if sense == "max" else "at least"
        failure = None
        if g["failed"]:
            parts = [
                f"{g['kind']} {f['index']}"
                + (f" (threat {f['threat']})" if f.get("threat") is not None else "")
                + f": {_fmt(f['value'], unit, 2)}, {word} {_fmt(f['limit'], unit, 2)}"
                for f in g["failed"][:5]
            ]
            more = len(g["failed"]) - len(parts)
            failure = (
                f"check {g['quantity']} failed at {len(g['failed'])} of {g['entries']} "
                f"{g['kind']} entries: " + "; ".join(parts) + (f"; and {more} more" if more else "")
            )
        first = g["failed"][0] if g["failed"] else {}
        out.append(
            Case(
                name=f"check {g['kind']} {g['quantity']}",
                value=worst.get("value"),
                limit=worst.get("limit"),
                unit=unit,
                sense=sense,
                failure=failure,
                anchor=_check_anchor(g["quantity"], first.get("threat")),
            )
        )
    return out


def _limited(
    name: str, value: float, limit: float, unit: str, sense: Literal["max", "min"], anchor: str
) -> Case:
    """A figure against its limit, failed (saying both) beyond it."""
    failure = None
    if value > limit if sense == "max" else value < limit:
        word = "at most" if sense == "max" else "at least"
        failure = f"{name}: {_fmt(value, unit)}, {word} {_fmt(limit, unit)}"
    return Case(
        name=name, value=value, limit=limit, unit=unit, sense=sense, failure=failure, anchor=anchor
    )


def _told(case: Case, said: Sequence[str], prefix: str, fallback: str) -> Case:
    """The score's own words on what was entered (which threat or zone, how long, how
    deep, in which phase) added to a failed case."""
    if case.failure is None:
        return case
    words = next((f for f in said if f.startswith(prefix)), fallback)
    return replace(case, failure=f"{case.failure}: {words}")


def _exposure_cases(v: Mapping[str, Any]) -> list[Case]:
    """Seconds in threats and in zones, fence breaches: each at most 0."""
    said = list(v.get("failures", ()))
    threats = v.get("threats_entered") or []
    case = _limited(
        "flight seconds in threats",
        float(v.get("seconds_inside_threats") or 0.0),
        0.0,
        "s",
        "max",
        f"threats[{threats[0]}]" if threats else "threats",
    )
    which = ", ".join(str(k) for k in threats) or "?"
    cases = [_told(case, said, "entered threat", f"threat(s) {which}")]
    case = _limited(
        "flight seconds in zones (no-fly, or out of an inclusion zone)",
        float(v.get("seconds_inside_zones") or 0.0),
        0.0,
        "s",
        "max",
        "zones",
    )
    zones = ", ".join(str(k) for k in v.get("zones_entered") or ()) or "?"
    cases.append(_told(case, said, "entered zone", f"zone(s) {zones}"))
    breaches = float(v.get("fence_breaches") or 0)
    cases.append(_limited("flight fence breaches", breaches, 0.0, "", "max", "zones"))
    return cases


# The score's failures the cases above (and the crash's) say; any other gets a case of its own.
_NAMED_FAILURES = ("crashed", "entered threat", "entered zone", "breached the fence",
                   "did not complete")  # fmt: skip


def flight_cases(block: Mapping[str, Any], *, max_failure_rate: float | None) -> list[Case]:
    """The flight's figures against their limits (cross-track has none of its own: it is
    gated by the baseline)."""
    v = block
    cases = [
        Case(name="flight legs cross-track p95", value=v["cross_track_p95_m"], unit="m"),
        Case(name="flight legs cross-track max", value=v["cross_track_max_m"], unit="m"),
        *_exposure_cases(v),
    ]
    required = v.get("required_min_agl_m")
    if required is not None:
        cases.append(
            _limited("flight min AGL", float(v["min_agl_m"]), float(required), "m", "min",
                     "vehicle.min_agl_m")
        )  # fmt: skip
    total = v.get("waypoints_total")
    if total is not None:
        reached = float(v["waypoints_reached"])
        cases.append(_limited("flight waypoints reached", reached, float(total), "", "min", ""))
    said = list(v.get("failures", ()))
    crash = v.get("crash")
    crashed = next((f for f in said if f.startswith("crashed")), f"crashed ({crash})")
    cases.append(Case(name="flight no crash", failure=crashed if crash else None))
    # Whatever else the score failed (and a future failure no figure above names).
    rest = [f for f in said if not f.startswith(_NAMED_FAILURES) and "above terrain" not in f]
    if rest:
        cases.append(Case(name="flight other failures", failure="; ".join(rest)))
    mc = v.get("monte_carlo")
    if mc is not None:
        cases.append(_monte_carlo_case(mc, max_failure_rate))
    return cases


def _monte_carlo_case(mc: Mapping[str, Any], max_failure_rate: float | None) -> Case:
    bound = float(mc["failure_upper_bound"])
    head = (
        f"Monte-Carlo: {mc['failed']} of {mc['flights']} flights failed, failure rate upper "
        f"{float(mc['confidence']):.0%} bound {bound:.1%}"
    )
    failure = None
    if not monte_carlo_passed(mc, max_failure_rate):
        limit = (
            "every flight must pass"
            if max_failure_rate is None
            else (f"above --max-failure-rate {max_failure_rate:.1%}")
        )
        shown = "; ".join(mc.get("failures", ()))
        failure = f"{head}, {limit}" + (f" ({shown})" if shown else "")
    return Case(
        name="flight Monte-Carlo failure rate bound",
        value=bound,
        limit=max_failure_rate,
        unit="1",
        sense="max" if max_failure_rate is not None else "",
        failure=failure,
        anchor="simulation",
    )


def suites(
    rows: Sequence[Mapping[str, Any]],
    *,
    max_failure_rate: float | None = None,
    regressions: Mapping[str, Sequence[Case]] | None = None,
) -> list[Suite]:
    """One suite per scenario (batch.json row): its status, its checks, its flight, and the
    baseline's verdicts (`regressions`, by scenario name)."""
    out = []
    for r in rows:
        cases: list[Case] = []
        if r.get("error"):
            cases.append(Case(name="planned and flown", error=f"raised {r['error']}"))
        if r.get("feasible") is False:
            cases.append(
                Case(
                    name="plan feasible",
                    failure="the planner found no feasible path "
                    f"(constraint violation {_fmt(r.get('violation'), digits=3)})",
                )
            )
        cases.extend(check_cases(r.get("check_groups") or ()))
        v = r.get("validation")
        if v is not None:
            cases.extend(flight_cases(v, max_failure_rate=max_failure_rate))
        elif "validation" in r and r.get("flyable"):
            cases.append(Case(name="flight", error="validation asked for, no flight report"))
        elif "validation" in r:
            cases.append(Case(name="flight", skipped="not flyable: not flown"))
        cases.extend((regressions or {}).get(str(r["name"]), ()))
        out.append(
            Suite(
                name=str(r["name"]),
                scenario_file=str(r.get("scenario_file") or ""),
                cases=tuple(cases),
            )
        )
    return out


# -- JUnit XML -----------------------------------------------------------------------------

# What XML 1.0 cannot hold at all, escaped or not: C0 controls but tab, newline and
# carriage return, surrogates, U+FFFE and U+FFFF (a scenario's name may hold them: YAML's
# "\a" escapes are one way in).
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def _xml(text: str) -> str:
    return _NOT_XML.sub("\ufffd", text)


def _describe(case: Case) -> str:
    if case.value is None:
        return ""
    text = f"value {_fmt(case.value, case.unit, 3)}"
    if case.limit is not None:
        word = "at most" if case.sense == "max" else "at least"
        text += f", limit {word} {_fmt(case.limit, case.unit, 3)}"
    return text


def junit_xml(all_suites: Sequence[Suite], *, name: str = "uavplan") -> str:
    """JUnit XML (the Ant/Jenkins format: testsuites > testsuite > testcase with failure,
    error, skipped and properties): one suite per scenario, one case per check and figure,
    the value and the limit as the case's properties."""
    root = ET.Element("testsuites", name=name)
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for s in all_suites:
        counts = {
            "tests": len(s.cases),
            "failures": len(s.failures),
            "errors": len(s.errors),
            "skipped": sum(1 for c in s.cases if c.skipped is not None),
        }
        attributes = {"name": s.name, **{k: str(v) for k, v in counts.items()}, "time": "0"}
        suite = ET.SubElement(root, "testsuite", attributes)
        if s.scenario_file:
            props = ET.SubElement(suite, "properties")
            ET.SubElement(props, "property", name="scenario_file", value=s.scenario_file)
        for c in s.cases:
            # The strictest common schema (Jenkins'): a case holds skipped, error, failure
            # and system-out, in that order, and no properties: the figure and its limit
            # are in system-out.
            case = ET.SubElement(suite, "testcase", name=c.name, classname=s.name, time="0")
            if c.skipped is not None:
                ET.SubElement(case, "skipped", message=c.skipped)
            if c.error is not None:
                error = ET.SubElement(case, "error", message=c.error, type="error")
                error.text = c.error
            if c.failure is not None:
                failure = ET.SubElement(case, "failure", message=c.failure, type=c.name)
                failure.text = c.failure
            described = _describe(c)
            if described:
                ET.SubElement(case, "system-out").text = described
        for k, v in counts.items():
            totals[k] += v
    for k, v in totals.items():
        if k != "skipped":  # testsuites has no skipped count in Jenkins' schema
            root.set(k, str(v))
    root.set("time", "0")
    for element in root.iter():
        for key, value in element.attrib.items():
            element.set(key, _xml(value))
        if element.text:
            element.text = _xml(element.text)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# -- the step summary ----------------------------------------------------------------------


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def summary_markdown(all_suites: Sequence[Suite], *, title: str = "uavplan validation") -> str:
    """GitHub-flavoured markdown for a job's step summary: a verdict per scenario, then each
    scenario's failures and its key figures against their limits."""
    passed = sum(1 for s in all_suites if s.passed)
    verdict = "passed" if passed == len(all_suites) else "FAILED"
    lines = [
        f"## {title}: {verdict}",
        "",
        f"{passed} of {len(all_suites)} scenarios passed.",
        "",
        "| scenario | verdict | failed | file |",
        "|---|---|---|---|",
    ]
    for s in all_suites:
        bad = [c.name for c in (*s.errors, *s.failures)]
        mark = ":white_check_mark: passed" if s.passed else ":x: failed"
        lines.append(
            f"| {_cell(s.name)} | {mark} | {_cell(', '.join(bad)) or '-'} "
            f"| `{_cell(s.scenario_file) or '-'}` |"
        )
    for s in all_suites:
        lines += ["", f"### {_cell(s.name)}", ""]
        for c in (*s.errors, *s.failures):
            lines.append(f"- :x: **{_cell(c.name)}**: {_cell(c.error or c.failure or '')}")
        figures = [c for c in s.cases if c.value is not None and not c.name.startswith("check")]
        if figures:
            lines += ["", "| figure | value | limit | result |", "|---|---|---|---|"]
            for c in figures:
                word = "" if c.limit is None else ("≤ " if c.sense == "max" else "≥ ")
                limit = "-" if c.limit is None else word + _fmt(c.limit, c.unit)
                lines.append(
                    f"| {_cell(c.name)} | {_fmt(c.value, c.unit)} | {limit} "
                    f"| {'pass' if c.passed else '**fail**'} |"
                )
        checks = [c for c in s.cases if c.name.startswith("check")]
        if checks:
            failed = sum(1 for c in checks if not c.passed)
            lines += ["", f"{len(checks) - failed} of {len(checks)} kinds of checks passed."]
    return _xml("\n".join(lines)) + "\n"


# -- GitHub annotations --------------------------------------------------------------------


def scenario_lines(text: str) -> dict[str, int]:
    """The 1-based line of each top-level key of a scenario YAML (`threats`), of each item
    of its top-level lists (`threats[2]`) and of each key one level down
    (`vehicle.min_agl_m`); {} when the text does not compose (the scenario was read
    already, so that does not happen for a file a run used)."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return {}
    out: dict[str, int] = {}
    if not isinstance(node, yaml.MappingNode):
        return out
    for key, value in node.value:
        name = str(key.value)
        out[name] = key.start_mark.line + 1
        if isinstance(value, yaml.SequenceNode):
            for i, item in enumerate(value.value):
                out[f"{name}[{i}]"] = item.start_mark.line + 1
        elif isinstance(value, yaml.MappingNode):
            for sub, _ in value.value:
                out[f"{name}.{sub.value}"] = sub.start_mark.line + 1
    return out


def _line_of(anchor: str, lines: Mapping[str, int]) -> int:
    """The anchor's line, else its top-level key's (a threat from a zones file, a key the
    file leaves to its default), else the first."""
    for key in (anchor, anchor.split("[", 1)[0].split(".", 1)[0]):
        if key in lines:
            return lines[key]
    return 1


def _escape_data(text: str) -> str:
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(text: str) -> str:
    return _escape_data(text).replace(":", "%3A").replace(",", "%2C")


def github_annotations(
    all_suites: Sequence[Suite], lines: Mapping[str, Mapping[str, int]]
) -> list[str]:
    """GitHub Actions workflow commands, one `::error file=...,line=...::` per failed case,
    on the scenario file's line it comes from (`lines`: `scenario_lines` per file)."""
    out = []
    for s in all_suites:
        where = lines.get(s.scenario_file, {})
        for c in (*s.errors, *s.failures):
            line = _line_of(c.anchor, where)
            title = f"{s.name}: {c.name}"
            out.append(
                _xml(
                    f"::error file={_escape_property(s.scenario_file)},line={line},"
                    f"title={_escape_property(title)}::{_escape_data(c.error or c.failure or '')}"
                )
            )
    return out


# -- the baseline --------------------------------------------------------------------------


class _Read(BaseModel):
    """A baseline's fields that are compared: other keys are left alone, so a batch.json
    of a later version (more keys) is still a baseline; numbers are numbers, finite."""

    model_config = ConfigDict(extra="ignore", frozen=True, allow_inf_nan=False)
    _numbers = field_validator("*", mode="before")(classmethod(numbers_are_numbers))  # type: ignore[arg-type]


class _MonteCarlo(_Read):
    flights: int = Field(ge=1)
    failed: int = Field(ge=0)
    failure_upper_bound: float = Field(ge=0, le=1)


class _Flight(_Read):
    cross_track_p95_m: float | None = Field(None, ge=0)
    cross_track_max_m: float | None = Field(None, ge=0)
    seconds_inside_threats: float = Field(0.0, ge=0)
    seconds_inside_zones: float = Field(0.0, ge=0)
    fence_breaches: int = Field(0, ge=0)
    monte_carlo: _MonteCarlo | None = None


class _Row(_Read):
    name: str = Field(min_length=1, max_length=1000)
    ok: bool
    validation: _Flight | None = None


class _Baseline(_Read):
    scenarios: list[_Row] = Field(max_length=MAX_BASELINE_SCENARIOS)


def parse_baseline(data: Any, *, source: str) -> dict[str, dict[str, Any]]:
    """A baseline (a batch.json, or a validation.json of `uavplan validate`) as rows by
    scenario name; bad input is a UserError naming the file and the field."""
    if isinstance(data, dict) and "scenarios" not in data and "cross_track_error_m" in data:
        document = parse_validation(data, source=source, error=UserError)
        block = flight_block(document)
        data = {"scenarios": [{"name": "*", "ok": document.passed, "validation": block}]}
    try:
        doc = _Baseline.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "document"
        raise UserError(
            f"not a batch.json baseline: {first['msg']}", path=source, field=where
        ) from None
    names = [r.name for r in doc.scenarios]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise UserError(f"scenario {twice!r} appears twice", path=source, field="scenarios")
    return {r.name: r.model_dump() for r in doc.scenarios}


def _worse(
    name: str, now: float | None, then: float | None, *, unit: str, allowed: float
) -> Case | None:
    """A failed case when `now` is above the baseline's `then` by more than `allowed`."""
    if now is None or then is None:
        return None
    limit = then + allowed
    failure = None
    if now > limit:
        failure = (
            f"{name} worsened: {_fmt(now, unit)}, baseline {_fmt(then, unit)} "
            f"(allowed up to {_fmt(limit, unit)})"
        )
    return Case(
        name=f"baseline {name}", value=now, limit=limit, unit=unit, sense="max", failure=failure
    )


def compare_with_baseline(
    rows: Sequence[Mapping[str, Any]],
    baseline: Mapping[str, Mapping[str, Any]],
) -> dict[str, list[Case]]:
    """Per scenario (by name), the baseline's test cases: each flight figure against the
    baseline's plus its tolerance; a scenario the baseline passed that fails now; a
    scenario the baseline does not hold is skipped (named). A baseline read from a
    validation.json (one mission, name "*") is every row's."""
    out: dict[str, list[Case]] = {}
    for r in rows:
        name = str(r["name"])
        then = baseline.get(name) or baseline.get("*")
        if then is None:
            out[name] = [Case(name="baseline", skipped=f"{name} is not in the baseline")]
            continue
        cases: list[Case] = []
        if then["ok"] and not r.get("ok"):
            cases.append(Case(name="baseline verdict", failure="passed in the baseline, fails now"))
        now_v, then_v = r.get("validation"), then.get("validation")
        if now_v is not None and then_v is not None:
            for key, label in (
                ("cross_track_p95_m", "legs cross-track p95"),
                ("cross_track_max_m", "legs cross-track max"),
            ):
                base = then_v.get(key)
                allowed = (
                    max(CROSS_TRACK_TOLERANCE * base, CROSS_TRACK_SLACK_M)
                    if base is not None
                    else 0.0
                )
                case = _worse(label, now_v.get(key), base, unit="m", allowed=allowed)
                if case is not None:
                    cases.append(case)
            for key, label, unit in (
                ("seconds_inside_threats", "seconds in threats", "s"),
                ("seconds_inside_zones", "seconds in zones", "s"),
                ("fence_breaches", "fence breaches", ""),
            ):
                case = _worse(label, now_v.get(key), then_v.get(key), unit=unit, allowed=0.0)
                if case is not None:
                    cases.append(case)
            mc_now, mc_then = now_v.get("monte_carlo"), then_v.get("monte_carlo")
            if mc_now is not None and mc_then is not None:
                case = _worse(
                    "Monte-Carlo failure rate bound",
                    float(mc_now["failure_upper_bound"]),
                    float(mc_then["failure_upper_bound"]),
                    unit="1",
                    allowed=1e-9,
                )
                if case is not None:
                    cases.append(case)
        elif then_v is not None and now_v is None and "validation" in r:
            cases.append(Case(name="baseline flight", failure="flown in the baseline, not now"))
        out[name] = cases
    return out
