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

from mission_planner.errors import InputError
from mission_planner.mission.documents import (
    BatchRow,
    CheckEntry,
    CheckGroup,
    FlightBlock,
    MonteCarloGate,
    ValidationDocument,
    parse_batch,
    parse_validation,
)
from mission_planner.mission.plan_file import CheckRecord
from mission_planner.path.flyable import QUANTITIES
from mission_planner.world.scenario import subject_name, threat_name, zone_name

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


def check_groups(checks: Iterable[CheckRecord] | None) -> tuple[CheckGroup, ...]:
    """plan.json's checks grouped by kind and quantity (one test case each): the worst
    entry against its limit and every failing entry. Notes are left out: they never fail
    a plan."""
    groups: dict[tuple[str, str], list[CheckRecord]] = {}
    for c in checks or ():
        if c.blocking:
            groups.setdefault((c.kind, c.quantity), []).append(c)
    out = []
    for (kind, quantity), entries in groups.items():
        sense = QUANTITIES.get(quantity, ("", "max"))[1]

        def margin(c: CheckRecord, sense: str = sense) -> float:
            """How far inside its limit (negative: beyond it)."""
            return (c.limit - c.value) if sense == "max" else (c.value - c.limit)

        worst = min(entries, key=margin)  # the first of the tightest
        out.append(
            CheckGroup(
                kind=kind,
                quantity=quantity,
                unit=entries[0].unit,
                sense="min" if sense == "min" else "max",
                entries=len(entries),
                worst=CheckEntry(index=worst.index, value=worst.value, limit=worst.limit),
                failed=tuple(_failed(c) for c in entries if not c.passed),
            )
        )
    return tuple(out)


def _failed(check: CheckRecord) -> CheckEntry:
    """A failing entry of a group: its threat said only when it names one."""
    threat = {} if check.threat is None else {"threat": check.threat}
    return CheckEntry(index=check.index, value=check.value, limit=check.limit, **threat)


def flight_block(validation: ValidationDocument) -> FlightBlock:
    """batch.json's `validation` block of one scenario from its validation.json document
    (with its `monte_carlo` block when there is one)."""
    v = validation
    mc = v.monte_carlo
    gate = None
    if mc is not None:
        gate = MonteCarloGate(
            flights=mc.flights,
            failed=mc.rates.failed.count,
            confidence=mc.confidence,
            failure_upper_bound=mc.rates.failed.upper_bound,
            failures=tuple(
                f"flight {f.index}: {'; '.join(f.failures)}" for f in mc.per_flight if not f.passed
            )[:FAILED_FLIGHTS_SHOWN],
        )
    return FlightBlock(
        passed=v.passed,
        cross_track_p95_m=v.cross_track_error_m.p95,
        cross_track_max_m=v.cross_track_error_m.max,
        min_agl_m=v.min_agl_m,
        required_min_agl_m=v.required_min_agl_m,
        seconds_inside_threats=v.threat_exposure.seconds_inside,
        threats_entered=tuple(sorted({k for p in v.phases for k in p.threats_entered})),
        seconds_inside_zones=v.zone_exposure.seconds_inside,
        zones_entered=v.zone_exposure.zones_entered,
        fence_breaches=v.fence_breaches,
        waypoints_reached=v.waypoints_reached,
        waypoints_total=v.waypoints_total,
        completed=v.completed,
        crash=None if v.crash is None else v.crash.what,
        failures=v.failures,
        **({} if gate is None else {"monte_carlo": gate}),  # written only when flown
    )


def monte_carlo_passed(gate: MonteCarloGate | None, max_failure_rate: float | None) -> bool:
    """Without a rate, every Monte-Carlo flight must pass; with one, the failure rate's upper
    confidence bound must not be above it."""
    if gate is None:
        return True
    if max_failure_rate is None:
        return gate.failed == 0
    return gate.failure_upper_bound <= max_failure_rate


def validation_row(
    name: str,
    scenario_name: str,
    scenario_file: str,
    validation: ValidationDocument,
    *,
    max_failure_rate: float | None = None,
) -> BatchRow:
    """`uavplan validate`'s one mission as a batch.json row (no plan, so no checks)."""
    block = flight_block(validation)
    return BatchRow(
        name=name,
        scenario=scenario_name,
        scenario_file=scenario_file,
        error=None,
        feasible=None,
        flyable=True,
        validation=block,
        ok=block.passed and monte_carlo_passed(block.monte_carlo, max_failure_rate),
    )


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


def check_cases(groups: Sequence[CheckGroup]) -> list[Case]:
    out = []
    for g in groups:
        word = "at most" if g.sense == "max" else "at least"
        failure = None
        if g.failed:
            parts = [
                f"{g.kind} {f.index}"
                + (f" ({subject_name(g.quantity, f.threat)})" if f.threat is not None else "")
                + f": {_fmt(f.value, g.unit, 2)}, {word} {_fmt(f.limit, g.unit, 2)}"
                for f in g.failed[:5]
            ]
            more = len(g.failed) - len(parts)
            failure = (
                f"check {g.quantity} failed at {len(g.failed)} of {g.entries} "
                f"{g.kind} entries: " + "; ".join(parts) + (f"; and {more} more" if more else "")
            )
        out.append(
            Case(
                name=f"check {g.kind} {g.quantity}",
                value=None if g.worst is None else g.worst.value,
                limit=None if g.worst is None else g.worst.limit,
                unit=g.unit,
                sense=g.sense,
                failure=failure,
                anchor=_check_anchor(g.quantity, g.failed[0].threat if g.failed else None),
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


def _exposure_cases(v: FlightBlock) -> list[Case]:
    """Seconds in threats and in zones, fence breaches: each at most 0."""
    threats = v.threats_entered
    case = _limited(
        "flight seconds in threats",
        v.seconds_inside_threats,
        0.0,
        "s",
        "max",
        f"threats[{threats[0]}]" if threats else "threats",
    )
    which = ", ".join(threat_name(k) for k in threats) or "?"
    cases = [_told(case, v.failures, "entered threat", f"threat(s) {which}")]
    case = _limited(
        "flight seconds in zones (no-fly, or out of an inclusion zone)",
        v.seconds_inside_zones,
        0.0,
        "s",
        "max",
        "zones",
    )
    zones = ", ".join(zone_name(k) for k in v.zones_entered) or "?"
    cases.append(_told(case, v.failures, "entered zone", f"zone(s) {zones}"))
    breaches = float(v.fence_breaches)
    cases.append(_limited("flight fence breaches", breaches, 0.0, "", "max", "zones"))
    return cases


# The score's failures the cases above (and the crash's) say; any other gets a case of its own.
_NAMED_FAILURES = ("crashed", "entered threat", "entered zone", "breached the fence",
                   "did not complete")  # fmt: skip


def flight_cases(block: FlightBlock, *, max_failure_rate: float | None) -> list[Case]:
    """The flight's figures against their limits (cross-track has none of its own: it is
    gated by the baseline)."""
    v = block
    cases = [
        Case(name="flight legs cross-track p95", value=v.cross_track_p95_m, unit="m"),
        Case(name="flight legs cross-track max", value=v.cross_track_max_m, unit="m"),
        *_exposure_cases(v),
    ]
    if v.required_min_agl_m is not None and v.min_agl_m is not None:
        cases.append(
            _limited("flight min AGL", v.min_agl_m, v.required_min_agl_m, "m", "min",
                     "vehicle.min_agl_m")
        )  # fmt: skip
    if v.waypoints_total is not None and v.waypoints_reached is not None:
        reached, total = float(v.waypoints_reached), float(v.waypoints_total)
        cases.append(_limited("flight waypoints reached", reached, total, "", "min", ""))
    said = v.failures
    crashed = next((f for f in said if f.startswith("crashed")), f"crashed ({v.crash})")
    cases.append(Case(name="flight no crash", failure=crashed if v.crash else None))
    # Whatever else the score failed (and a future failure no figure above names).
    rest = [f for f in said if not f.startswith(_NAMED_FAILURES) and "above terrain" not in f]
    if rest:
        cases.append(Case(name="flight other failures", failure="; ".join(rest)))
    if v.monte_carlo is not None:
        cases.append(_monte_carlo_case(v.monte_carlo, max_failure_rate))
    return cases


def _monte_carlo_case(mc: MonteCarloGate, max_failure_rate: float | None) -> Case:
    bound = mc.failure_upper_bound
    head = (
        f"Monte-Carlo: {mc.failed} of {mc.flights} flights failed, failure rate upper "
        f"{mc.confidence:.0%} bound {bound:.1%}"
    )
    failure = None
    if not monte_carlo_passed(mc, max_failure_rate):
        limit = (
            "every flight must pass"
            if max_failure_rate is None
            else (f"above --max-failure-rate {max_failure_rate:.1%}")
        )
        shown = "; ".join(mc.failures)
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
    rows: Sequence[BatchRow],
    *,
    max_failure_rate: float | None = None,
    regressions: Mapping[str, Sequence[Case]] | None = None,
) -> list[Suite]:
    """One suite per scenario (batch.json row): its status, its checks, its flight, and the
    baseline's verdicts (`regressions`, by scenario name)."""
    out = []
    for r in rows:
        cases: list[Case] = []
        if r.error:
            cases.append(Case(name="planned and flown", error=f"raised {r.error}"))
        if r.feasible is False:
            cases.append(
                Case(
                    name="plan feasible",
                    failure="the planner found no feasible path "
                    f"(constraint violation {_fmt(r.violation, digits=3)})",
                )
            )
        cases.extend(check_cases(r.check_groups))
        if r.validation is not None:
            cases.extend(flight_cases(r.validation, max_failure_rate=max_failure_rate))
        elif r.validated and r.flyable:
            cases.append(Case(name="flight", error="validation asked for, no flight report"))
        elif r.validated:
            cases.append(Case(name="flight", skipped="not flyable: not flown"))
        cases.extend((regressions or {}).get(r.name, ()))
        out.append(Suite(name=r.name, scenario_file=r.scenario_file, cases=tuple(cases)))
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


def parse_baseline(data: Any, *, source: str) -> dict[str, BatchRow]:
    """A baseline (a batch.json, or a validation.json of `uavplan validate`) as rows by
    scenario name, each read through its file's model; bad input is a InputError naming the
    file and the field."""
    if isinstance(data, dict) and "scenarios" not in data and "cross_track_error_m" in data:
        document = parse_validation(data, source=source, error=InputError)
        block = flight_block(document)
        rows: tuple[BatchRow, ...] = (BatchRow(name="*", ok=document.passed, validation=block),)
    else:
        rows = parse_batch(data, source=source, error=InputError).scenarios
    names = [r.name for r in rows]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise InputError(f"scenario {twice!r} appears twice", path=source, field="scenarios")
    return {r.name: r for r in rows}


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
    rows: Sequence[BatchRow], baseline: Mapping[str, BatchRow]
) -> dict[str, list[Case]]:
    """Per scenario (by name), the baseline's test cases: each flight figure against the
    baseline's plus its tolerance; a scenario the baseline passed that fails now; a
    scenario the baseline does not hold is skipped (named). A baseline read from a
    validation.json (one mission, name "*") is every row's."""
    out: dict[str, list[Case]] = {}
    for r in rows:
        then = baseline.get(r.name) or baseline.get("*")
        if then is None:
            out[r.name] = [Case(name="baseline", skipped=f"{r.name} is not in the baseline")]
            continue
        cases: list[Case] = []
        if then.ok and not r.ok:
            cases.append(Case(name="baseline verdict", failure="passed in the baseline, fails now"))
        if r.validation is not None and then.validation is not None:
            cases += _flight_regressions(r.validation, then.validation)
        elif then.validation is not None and r.validation is None and r.validated:
            cases.append(Case(name="baseline flight", failure="flown in the baseline, not now"))
        out[r.name] = cases
    return out


def _flight_regressions(now: FlightBlock, then: FlightBlock) -> list[Case]:
    """Each flight figure worse than the baseline's by more than its tolerance."""
    cases: list[Case | None] = []
    for label, a, b in (
        ("legs cross-track p95", now.cross_track_p95_m, then.cross_track_p95_m),
        ("legs cross-track max", now.cross_track_max_m, then.cross_track_max_m),
    ):
        allowed = max(CROSS_TRACK_TOLERANCE * b, CROSS_TRACK_SLACK_M) if b is not None else 0.0
        cases.append(_worse(label, a, b, unit="m", allowed=allowed))
    for label, a, b, unit in (
        ("seconds in threats", now.seconds_inside_threats, then.seconds_inside_threats, "s"),
        ("seconds in zones", now.seconds_inside_zones, then.seconds_inside_zones, "s"),
        ("fence breaches", float(now.fence_breaches), float(then.fence_breaches), ""),
    ):
        cases.append(_worse(label, a, b, unit=unit, allowed=0.0))
    if now.monte_carlo is not None and then.monte_carlo is not None:
        cases.append(
            _worse(
                "Monte-Carlo failure rate bound",
                now.monte_carlo.failure_upper_bound,
                then.monte_carlo.failure_upper_bound,
                unit="1",
                allowed=1e-9,
            )
        )
    return [c for c in cases if c is not None]
