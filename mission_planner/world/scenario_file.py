"""Scenario files (`missions/*.yaml`): the door in. The YAML read (its size and nesting
bounded before anything is built from it), validated against the schema
(`mission_planner.world.scenario`), its geographic positions turned into map units and its
files read (`geo_input`), then checked where a plan from it could never fly: every
position within the limits, the start and goal clear of the threats and above the terrain.
Everything downstream gets the validated, frozen `Scenario`.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from mission_planner.errors import ScenarioError
from mission_planner.fileio import read_text_limited
from mission_planner.limits import (
    MAX_ALTITUDE_M,
    MAX_CLIMB_OUT_M,
    MAX_NESTING,
    MAX_OFFSET_M,
    MAX_SCENARIO_BYTES,
    MAX_TAKEOFF_HEIGHT_M,
    MAX_TERRAIN_SAMPLES,
    MAX_YAML_NODES,
    MIN_ALTITUDE_M,
    MIN_FEATURE_M,
)
from mission_planner.world import geo_input
from mission_planner.world.scenario import GridSpec, Scenario, threat_name
from mission_planner.world.sections import END_BEHAVIOURS
from mission_planner.world.terrain import Terrain


def section_error(
    exc: ValidationError,
    *,
    source: str,
    section: str,
) -> ScenarioError:
    """One ScenarioError for the problems pydantic found in a scenario's `section` (a
    command-line override of `simulation:` or `planner:`): `file: section.field: ...`."""
    return _scenario_error(exc, source=source or "<scenario>", prefix=(section,))


def _tidy_loc(loc: tuple[int | str, ...]) -> tuple[int | str, ...]:
    # pydantic puts the tag of a discriminated union in the path (mission.end.land.x):
    # the file has no such level, so drop it (mission.end.x).
    return tuple(
        part
        for i, part in enumerate(loc)
        if not (i > 0 and loc[i - 1] == "end" and part in END_BEHAVIOURS)
    )


def _field_path(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in _tidy_loc(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _describe(error: dict[str, Any]) -> str:
    message = str(error["msg"])
    message = message.removeprefix("Value error, ")
    if error["type"] == "extra_forbidden":
        return "unknown field (check its spelling)"
    if error["type"] == "missing":
        return "required field is missing"
    got = error.get("input")
    if error["type"] not in {"model_type"} and not isinstance(got, dict | list):
        message += f" (got {got!r:.60})"
    return message


MAX_LISTED_PROBLEMS = 5


def _scenario_error(
    exc: ValidationError, *, source: str, prefix: tuple[int | str, ...] = ()
) -> ScenarioError:
    """The first problem as the error's field and message, the next few listed after it.
    An unknown field comes first: a misspelt name also makes the right one 'missing', and
    the misspelling is the mistake to fix."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    others = [
        f"{_field_path((*prefix, *e['loc']))}: {_describe(dict(e))}"
        for e in errors[1 : 1 + MAX_LISTED_PROBLEMS]
    ]
    hidden = len(errors) - 1 - len(others)
    more = f"; also {'; '.join(others)}" if others else ""
    more += f" (and {hidden} more)" if hidden > 0 else ""
    return ScenarioError(
        _describe(dict(first)) + more,
        path=source,
        field=_field_path((*prefix, *first["loc"])),
    )


def parse_scenario(
    data: Any, *, source: str = "<scenario>", base_dir: Path | None = None
) -> Scenario:
    """Validate already-parsed YAML; a ScenarioError names the bad fields. DEM and zones
    files are found relative to `base_dir` (default: the source's folder, or the current
    one); geographic positions are turned into map units (`geo_input`)."""
    if not isinstance(data, dict):
        raise ScenarioError("expected a mapping of scenario fields at the top level", path=source)
    data, agl = geo_input.localise(data, source=source)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise _scenario_error(exc, source=source) from None
    scenario = scenario.model_copy(update={"source": source})
    if base_dir is None:
        base_dir = Path(source).parent if Path(source).is_file() else Path.cwd()
    scenario = geo_input.attach_files(scenario, base_dir=base_dir, agl=agl)
    _check_bounds(scenario)
    if scenario.terrain.grid is None or scenario.terrain.grid.heights is not None:
        _check_ends(scenario)  # (a grid still in its file is checked once it is read)
    return scenario


def _check_bounds(scenario: Scenario) -> None:
    """Every position and size in map units within the limits once scaled to metres
    (docs/limits.md): places within MAX_OFFSET_M of home, altitudes within
    MIN_ALTITUDE_M..MAX_ALTITUDE_M, terrain features no finer than MIN_FEATURE_M, so that
    nothing downstream is sized by a corrupt number (a 1e300 start, a 1e-300 spread)."""
    s = scenario.scale
    places: list[tuple[str, float]] = []  # (field, metres east or north of home)
    heights: list[tuple[str, float]] = []  # (field, metres of altitude or height)
    features: list[tuple[str, float]] = []  # (field, metres: a length sampling must resolve)
    for label, point in (("start", scenario.start), ("goal", scenario.goal)):
        places += [(f"{label}[0]", point[0] * s), (f"{label}[1]", point[1] * s)]
        heights.append((f"{label}[2]", point[2] * s))
    for k, threat in enumerate(scenario.threats):
        where = f"threats[{k}]"
        places += [(f"{where}.center[{i}]", c * s) for i, c in enumerate(threat.center)]
        places.append((f"{where}.radius", threat.radius * s))
    p = scenario.planner
    places.append(("planner.lateral_range", p.lateral_range * s))
    if p.min_altitude is not None:
        heights.append(("planner.min_altitude", p.min_altitude * s))
    terrain = scenario.terrain
    if terrain.base is not None:
        b = terrain.base
        for name in ("a", "b", "c", "d", "e", "f", "g"):
            if abs(getattr(b, name)) > 1000:
                raise ScenarioError(
                    f"expected a coefficient from -1000 to 1000, got {getattr(b, name):g}",
                    path=scenario.source or "<scenario>",
                    field=f"terrain.base.{name}",
                )
        heights += [("terrain.base.amplitude", b.amplitude * s)]
        heights += [("terrain.base.offset", b.offset * s)]
        features.append(("terrain.base.wavelength", b.wavelength * s))
    for k, peak in enumerate(terrain.peaks):
        where = f"terrain.peaks[{k}]"
        places += [(f"{where}.center[{i}]", c * s) for i, c in enumerate(peak.center)]
        heights.append((f"{where}.height", peak.height * s))
        features += [(f"{where}.spread[{i}]", w * s) for i, w in enumerate(peak.spread)]
    if terrain.grid is not None:
        g = terrain.grid
        places += [(f"terrain.grid.origin[{i}]", c * s) for i, c in enumerate(g.origin)]
        features.append(("terrain.grid.spacing", g.spacing * s))
        if g.heights is not None:
            rows, cols = len(g.heights), len(g.heights[0])
            places.append(("terrain.grid.heights", max(rows, cols) * g.spacing * s))
            low = min(min(row) for row in g.heights) * s
            high = max(max(row) for row in g.heights) * s
            heights += [("terrain.grid.heights", low), ("terrain.grid.heights", high)]

    def refuse(field: str, value_m: float, expected: str) -> ScenarioError:
        return ScenarioError(
            f"{value_m:.6g} m (x frame.metres_per_unit {s:g}) is {expected}",
            path=scenario.source or "<scenario>",
            field=field,
        )

    for field, metres in places:
        if not abs(metres) <= MAX_OFFSET_M:
            raise refuse(field, metres, f"beyond the local frame's {MAX_OFFSET_M:g} m of home")
    for field, metres in heights:
        if not MIN_ALTITUDE_M <= metres <= MAX_ALTITUDE_M:
            raise refuse(field, metres, f"outside {MIN_ALTITUDE_M:g} to {MAX_ALTITUDE_M:g} m")
    for field, metres in features:
        if not metres >= MIN_FEATURE_M:
            raise refuse(field, metres, f"finer than {MIN_FEATURE_M:g} m")
    _check_climb_out(scenario)


def _check_climb_out(scenario: Scenario) -> None:
    """The take-off's height (given, or the start's above home) within
    MAX_TAKEOFF_HEIGHT_M and its climb's horizontal length within MAX_CLIMB_OUT_M: the
    check samples the climb and the turns back from it along that length."""
    spec = scenario.mission.takeoff
    if not spec.enabled:
        return
    source = scenario.source or "<scenario>"
    height = spec.altitude_m
    if height is None:
        height = scenario.start[2] * scenario.scale - scenario.frame.home.altitude_m
        if height > MAX_TAKEOFF_HEIGHT_M:
            raise ScenarioError(
                f"the take-off climbs to the start, {height:.6g} m above home: more than "
                f"{MAX_TAKEOFF_HEIGHT_M:g} m (give a lower mission.takeoff.altitude_m, or "
                "disable the take-off for an airborne start)",
                path=source,
                field="mission.takeoff.altitude_m",
            )
    climb = spec.climb_deg if spec.climb_deg is not None else scenario.vehicle.max_climb_deg
    length = height / math.tan(math.radians(climb))
    if length > MAX_CLIMB_OUT_M:
        field = "vehicle.max_climb_deg" if spec.climb_deg is None else "mission.takeoff.climb_deg"
        raise ScenarioError(
            f"a climb of {climb:g} deg to {height:.6g} m above home runs {length / 1000:.6g} km: "
            f"more than the {MAX_CLIMB_OUT_M / 1000:g} km a climb-out may take (a steeper "
            "climb or a lower take-off)",
            path=source,
            field=field,
        )


def _check_sampling(scenario: Scenario, feature_m: float) -> None:
    """The planner samples the terrain over its corridor at a quarter of the finest
    feature: refuse a corridor that would take more than MAX_TERRAIN_SAMPLES heights."""
    s = scenario.scale
    length = math.hypot(scenario.goal[0] - scenario.start[0], scenario.goal[1] - scenario.start[1])
    step = feature_m / 4
    if not step > 0 or math.isinf(step):
        return
    samples = (length * s / step + 1) * (2 * scenario.planner.lateral_range * s / step + 1)
    if samples > MAX_TERRAIN_SAMPLES:
        raise ScenarioError(
            f"the finest terrain feature is {feature_m:.3g} m across a corridor of "
            f"{length * s / 1000:.3g} km by {2 * scenario.planner.lateral_range * s / 1000:.3g} "
            f"km: sampling it would take {samples:.3g} heights, more than the "
            f"{MAX_TERRAIN_SAMPLES:.3g} allowed (coarser terrain, or a shorter corridor)",
            path=scenario.source or "<scenario>",
            field="terrain",
        )


def _check_ends(scenario: Scenario) -> None:
    """Start and goal where a flight can begin and end: outside every threat and its
    margin, and at least the minimum height above the terrain. A plan from anywhere else
    can never be feasible, and the planner would spend its whole budget to say so."""
    s = scenario.scale
    v = scenario.vehicle
    terrain = Terrain.of(scenario)
    if not terrain.flat:
        _check_sampling(scenario, terrain.feature_size_m())
    for label, point in (("start", scenario.start), ("goal", scenario.goal)):
        x, y, z = (c * s for c in point)
        if z > v.max_altitude_m:
            raise ScenarioError(
                f"the {label} altitude {z:g} m is above vehicle.max_altitude_m "
                f"({v.max_altitude_m:g} m)",
                path=scenario.source or "<scenario>",
                field=label,
            )
        for k, threat in enumerate(scenario.threats):
            gap = math.hypot(x - threat.center[0] * s, y - threat.center[1] * s)
            gap -= threat.radius * s
            if gap < v.threat_margin_m:
                where = "inside" if gap < 0 else f"{gap:.0f} m from the edge of"
                raise ScenarioError(
                    f"the {label} is {where} threat {threat_name(k)} (threats[{k}], centre "
                    f"{list(threat.center)}, "
                    f"radius {threat.radius:g}): it must be at least vehicle.threat_margin_m "
                    f"({v.threat_margin_m:g} m) outside every threat",
                    path=scenario.source or "<scenario>",
                    field=label,
                )
        agl = z - float(terrain(x, y))
        if agl < v.planned_agl_m:
            margin = ""
            if v.agl_margin_m and agl >= v.min_agl_m:
                margin = (
                    f" + vehicle.agl_margin_m ({v.agl_margin_m:g} m): planned paths keep both, "
                    f"so the margin can be at most {math.floor(agl - v.min_agl_m):g} m here"
                )
            raise ScenarioError(
                f"the {label} is {agl:.0f} m above the terrain there, below "
                f"vehicle.min_agl_m ({v.min_agl_m:g} m){margin}",
                path=scenario.source or "<scenario>",
                field=label,
            )


def _read_grid_file(grid: GridSpec, base_dir: Path, source: str) -> GridSpec:
    assert grid.file is not None
    path = base_dir / grid.file
    try:
        text = read_text_limited(
            path, max_bytes=MAX_SCENARIO_BYTES, what="height grid", error=ScenarioError
        )
    except ScenarioError as exc:
        raise ScenarioError(
            f"height grid {path}: {exc.problem}", path=source, field="terrain.grid.file"
        ) from None
    rows: list[tuple[float, ...]] = []
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            rows.append(tuple(float(cell) for cell in row))
        except ValueError:
            raise ScenarioError(
                f"line {number}: expected comma-separated numbers", path=str(path)
            ) from None
    try:
        return GridSpec(origin=grid.origin, spacing=grid.spacing, heights=tuple(rows))
    except ValidationError as exc:
        raise ScenarioError(_describe(dict(exc.errors()[0])), path=str(path)) from None


class _StrictLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (YAML says keys are
    unique; PyYAML would keep the last silently, and the first is then a lost setting)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            if isinstance(key, str | int | float | bool) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"{key!r} is given twice in one mapping", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 (PyYAML) reads a number written with an exponent but no point, `1e3` or
# `-2E-4`, as text; YAML 1.2 and every other reader of the file read a number, and so do we.
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9]+[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _load_yaml(text: str, source: str) -> Any:
    """The YAML document in `text`, its size and nesting measured with aliases expanded
    before anything is built from it (an alias bomb is refused, never expanded)."""
    try:
        loader = _StrictLoader(text)  # checks the characters first (no NUL, no C0)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"invalid YAML: {exc}", path=source) from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        problem = _yaml_size_problem(node)
        if problem is not None:
            raise ScenarioError(problem, path=source)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"{where}invalid YAML: {problem}", path=source) from None
    except RecursionError:
        raise ScenarioError(
            f"nested deeper than {MAX_NESTING} levels: not a scenario", path=source
        ) from None
    finally:
        loader.dispose()  # type: ignore[no-untyped-call]


def _yaml_size_problem(root: yaml.Node) -> str | None:
    """Why the document under `root` is too large or too deep once its aliases are
    expanded (an alias is the same node object reached twice), or None."""
    size: dict[int, tuple[int, int]] = {}  # id(node) -> (nodes, depth) expanded
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    busy: set[int] = set()
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if isinstance(node, yaml.ScalarNode):
            size[key] = (1, 0)
            continue
        children = [
            child
            for entry in node.value
            for child in (entry if isinstance(node, yaml.MappingNode) else (entry,))
        ]
        if not children_done:
            if key in size:
                continue
            if key in busy:
                return "an alias refers to a node that contains it: not a scenario"
            busy.add(key)
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in size)
            continue
        busy.discard(key)
        nodes = 1 + sum(size[id(child)][0] for child in children)
        depth = 1 + max((size[id(child)][1] for child in children), default=0)
        if depth > MAX_NESTING:
            return f"nested deeper than {MAX_NESTING} levels: not a scenario"
        if nodes > MAX_YAML_NODES:
            return (
                f"more than {MAX_YAML_NODES:,} values once its aliases are expanded: "
                "not a scenario (an alias bomb?)"
            )
        size[key] = (nodes, depth)
    return None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; a height grid file is read relative to it."""
    file = Path(path)
    source = str(path)
    text = read_text_limited(
        file, max_bytes=MAX_SCENARIO_BYTES, what="scenario", error=ScenarioError
    )
    data = _load_yaml(text, source)
    scenario = parse_scenario(data, source=source, base_dir=file.parent)
    grid = scenario.terrain.grid
    if grid is not None and grid.file is not None:
        terrain = scenario.terrain.model_copy(
            update={"grid": _read_grid_file(grid, file.parent, source)}
        )
        scenario = scenario.model_copy(update={"terrain": terrain})
        _check_bounds(scenario)
        _check_ends(scenario)
    return scenario
