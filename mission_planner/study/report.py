"""DIR/report.html: one self-contained page (plotly's JavaScript embedded, works offline)
showing what an operator looks at before the numbers: the plan in 3-D and from above, the
altitude profile and cross-track error of its flight by phase, the checks tightest first;
then the cost terms, constraints, flight metrics and per-phase metrics as tables."""

from __future__ import annotations

import csv
import html
import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mission_planner.errors import InputError, MissionFileError
from mission_planner.fileio import (
    input_directory,
    output_file,
    read_text_limited,
    write_text_atomic,
)
from mission_planner.limits import MAX_FLIGHT_CSV_BYTES
from mission_planner.mission.documents import read_validation_json
from mission_planner.mission.plan_file import PlanDocument, read_plan_json
from mission_planner.path.flyable import QUANTITIES
from mission_planner.world.scenario import Scenario, subject_name, threat_name, zone_name
from mission_planner.world.terrain import Terrain

Array = NDArray[np.float64]

REPORT_NAME = "report.html"
TERRAIN_NODES = 90  # per side of the terrain surface: detail enough, a page of modest size
# Per trace of the flown track: an hour's flight logged at 10 Hz stays a page of modest size.
MAX_TRACE_POINTS = 3000
# A passing check this close to its limit (a fraction of the limit) stays in view.
TIGHT_FRACTION = 0.05
# A flown sample farther than this from the planned path has no planned altitude beside it.
STATION_TOLERANCE_M = 100.0
_FLIGHT_COLUMNS = ("x_m", "y_m", "z_m")
PHASE_COLOURS = {
    "takeoff": "seagreen",
    "transit": "mediumpurple",
    "legs": "darkorange",
    "ending": "teal",
}
_OTHER_COLOURS = ("sienna", "slategray", "olive", "deeppink")


# -- reading the run directory -------------------------------------------------------


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightTrack:
    """The columns of a flight.csv the report draws; those an older file lacks are None."""

    position_m: Array  # (N, 3) x east, y north, z AMSL
    time_s: Array | None = None
    cross_track_m: Array | None = None
    phase: tuple[str, ...] | None = None  # per sample: takeoff, transit, legs, ending


def read_flight_track(path: str | os.PathLike[str]) -> FlightTrack:
    """The flown positions of a flight.csv written by `uavplan validate`, with its times,
    cross-track errors and phases when the file has those columns."""
    source = str(path)
    text = read_text_limited(path, max_bytes=MAX_FLIGHT_CSV_BYTES, what="flight.csv")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None:
        raise MissionFileError("empty file: expected a header row", path=source)
    missing = [c for c in _FLIGHT_COLUMNS if c not in header]
    if missing:
        raise MissionFileError(
            f"header lacks column(s) {', '.join(missing)} (found {', '.join(header)})",
            path=source,
        )
    numeric = [c for c in (*_FLIGHT_COLUMNS, "time_s", "cross_track_error_m") if c in header]
    cols = [header.index(c) for c in numeric]
    phase_col = header.index("phase") if "phase" in header else None
    rows, phases = [], []
    for number, row in enumerate(reader, start=2):
        if not row:
            continue
        try:
            rows.append([float(row[c]) for c in cols])
        except (ValueError, IndexError):
            raise MissionFileError(
                f"line {number}: expected numbers in columns {', '.join(numeric)}",
                path=source,
            ) from None
        if phase_col is not None:
            phases.append(row[phase_col].strip() if phase_col < len(row) else "")
    table = np.asarray(rows, dtype=float).reshape(-1, len(cols))
    column = {name: table[:, i] for i, name in enumerate(numeric)}
    # The cross-track error may be nan: a phase flown without a reference to measure it by.
    timed = [c for c in numeric if c != "cross_track_error_m"]
    if not all(np.isfinite(column[c]).all() for c in timed):
        raise MissionFileError(f"{', '.join(timed)} must be finite numbers", path=source)
    return FlightTrack(
        position_m=table[:, :3],
        time_s=column.get("time_s"),
        cross_track_m=column.get("cross_track_error_m"),
        phase=tuple(phases) if phase_col is not None and any(phases) else None,
    )


def read_flight_csv(path: str | os.PathLike[str]) -> Array:
    """The flown positions (x_m, y_m, z_m) of a flight.csv written by `uavplan validate`."""
    return read_flight_track(path).position_m


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _points(value: Any, width: int) -> Array | None:
    """A list of `width`-long lists of finite numbers as an array, else None."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if array.ndim != 2 or array.shape[1] != width or not np.isfinite(array).all():
        return None
    return array


@dataclass(frozen=True, kw_only=True)
class Takeoff:
    """plan.json's `takeoff` record, as far as it could be read."""

    heading_deg: float | None
    climb_out_enu_m: Array | None


def takeoff_of(record: Any) -> Takeoff | None:
    """The take-off heading and climb-out of a raw plan.json `takeoff` record; None if it
    has neither in a usable form (a plan.json written before the record existed)."""
    if not isinstance(record, dict):
        return None
    heading = _number(record.get("heading_deg"))
    climb = _points(record.get("climb_out_enu_m"), 3)
    if climb is not None and len(climb) < 2:
        climb = None
    if heading is None and climb is None:
        return None
    return Takeoff(heading_deg=heading, climb_out_enu_m=climb)


@dataclass(frozen=True, kw_only=True)
class Ending:
    """validation.json's `ending`: how the flight ended, and its loiter circle if any."""

    kind: str
    center_m: tuple[float, float] | None
    radius_checked_m: float | None
    radius_flown_m: float | None


def ending_of(record: Any) -> Ending | None:
    if not isinstance(record, dict):
        return None
    center = _points([record.get("center_m")], 2)
    return Ending(
        kind=str(record.get("kind", "")),
        center_m=None if center is None else (float(center[0, 0]), float(center[0, 1])),
        radius_checked_m=_number(record.get("radius_checked_m")),
        radius_flown_m=_number(record.get("radius_flown_m")),
    )


@dataclass(frozen=True, kw_only=True)
class PhaseSpan:
    """One phase of the flight: its times and the samples of the track it covers (`last`
    is the first sample of the next phase, so that the pieces of the track join)."""

    name: str
    start_s: float | None
    end_s: float | None
    first: int
    last: int


def phase_records(validation: dict[str, Any] | None) -> list[dict[str, Any]] | None:
    """validation.json's `phases`, each with a name and finite start and end times; None
    when the file has none or they are not in that form."""
    phases = None if validation is None else validation.get("phases")
    if not isinstance(phases, list) or not phases:
        return None
    for p in phases:
        if not isinstance(p, dict) or not isinstance(p.get("name"), str):
            return None
        if _number(p.get("start_s")) is None or _number(p.get("end_s")) is None:
            return None
    return phases


def phase_spans(records: list[dict[str, Any]] | None, flight: FlightTrack) -> list[PhaseSpan]:
    """The phases from validation.json's records when there are any (and the track has
    times), else from flight.csv's `phase` column; empty when neither says."""
    n = len(flight.position_m)
    if n == 0:
        return []
    t = flight.time_s
    if records is not None and t is not None:
        spans = []
        for p in records:
            start, end = float(p["start_s"]), float(p["end_s"])
            first = int(np.searchsorted(t, start, side="left"))
            last = int(np.searchsorted(t, end, side="left"))
            spans.append(PhaseSpan(
                name=p["name"], start_s=start, end_s=end,
                first=min(first, n - 1), last=min(last, n - 1),
            ))  # fmt: skip
        return spans
    if flight.phase is None:
        return []
    labels = flight.phase
    starts = [0] + [i for i in range(1, n) if labels[i] != labels[i - 1]]
    ends = [*starts[1:], n - 1]
    return [
        PhaseSpan(
            name=labels[a] or "(none)",
            start_s=None if t is None else float(t[a]),
            end_s=None if t is None else float(t[b]),
            first=a,
            last=b,
        )
        for a, b in zip(starts, ends, strict=True)
    ]


def _sample_labels(flight: FlightTrack, spans: Sequence[PhaseSpan]) -> list[str] | None:
    """The phase of each flown sample: flight.csv's column, else from the spans."""
    if flight.phase is not None:
        return list(flight.phase)
    if not spans:
        return None
    labels = ["(none)"] * len(flight.position_m)
    for span in spans:
        labels[span.first : span.last] = [span.name] * (span.last - span.first)
    labels[spans[-1].last] = spans[-1].name
    return labels


def _phase_colour(name: str, names: Sequence[str]) -> str:
    if name in PHASE_COLOURS:
        return PHASE_COLOURS[name]
    others = [n for n in names if n not in PHASE_COLOURS]
    return _OTHER_COLOURS[others.index(name) % len(_OTHER_COLOURS)] if name in others else "gray"


def _decimate(n: int, keep: Iterable[int] = (), limit: int = MAX_TRACE_POINTS) -> NDArray[np.intp]:
    """Indices of at most `limit` of n samples, evenly spread, always with the first, the
    last and those in `keep` (phase boundaries, the worst sample)."""
    if n <= limit:
        return np.arange(n, dtype=np.intp)
    kept = np.unique(np.clip(np.fromiter(keep, dtype=np.intp), 0, n - 1))[: limit // 2]
    base = np.linspace(0, n - 1, max(limit - len(kept), 2)).round().astype(np.intp)
    return np.union1d(base, kept)


def _smoothed_path(plan: PlanDocument, scenario: Scenario, waypoints: Array) -> Array | None:
    """plan.json's `path_enu_m`, else the waypoints smoothed here; None if not flyable."""
    if plan.path is not None:
        return plan.path
    from mission_planner.path.flyable import smooth_path

    try:
        return smooth_path(waypoints, scenario).points_enu_m
    except (InputError, ArithmeticError):
        return None  # e.g. a leg too short for its fillets: the polyline is still shown


# -- the 3-D figure --------------------------------------------------------------------


def _cylinder(cx: float, cy: float, r: float, z0: float, z1: float) -> tuple[Array, ...]:
    theta = np.linspace(0, 2 * np.pi, 48)
    th, zz = np.meshgrid(theta, np.array([z0, z1]))
    return cx + r * np.cos(th), cy + r * np.sin(th), zz


def _draw_zones(fig: Any, scenario: Scenario, land: Terrain) -> None:
    """Each zone's boundary draped on the ground (no-fly red, threat orange, inclusion
    green), its altitude band in the hover text."""
    import plotly.graph_objects as go

    from mission_planner.world.zones import scenario_zones

    colours = {"no_fly": "crimson", "threat": "darkorange", "inclusion": "green"}
    for k, zone in enumerate(scenario_zones(scenario)):
        ring = zone.kernel_vertices_m() if zone.center_m is not None else zone.vertices_m
        closed = np.vstack([ring, ring[:1]])
        steps = np.hypot(*np.diff(closed, axis=0).T)
        dense = [
            closed[i] + t[:, None] * (closed[i + 1] - closed[i])
            for i, t in enumerate(np.linspace(0, 1, max(int(n / 50), 1) + 1)[:-1] for n in steps)
        ]
        xy = np.vstack([*dense, closed[:1]])
        lo, hi = zone.spec.band_m
        band = "" if np.isinf(lo) and np.isinf(hi) else f", {lo:g} to {hi:g} m"
        fig.add_trace(
            go.Scatter3d(
                x=xy[:, 0], y=xy[:, 1], z=land(xy[:, 0], xy[:, 1]) + 5.0, mode="lines",
                line={"color": colours[zone.spec.kind], "width": 5},
                name=f"zone {zone_name(k)}: {zone.spec.label}",
                hovertemplate=f"{zone.spec.kind} zone {zone_name(k)}{band}<extra></extra>",
            )
        )  # fmt: skip


def scene_figure(
    scenario: Scenario,
    waypoints: Array,
    smoothed: Array | None = None,
    flown: Array | None = None,
) -> Any:
    """A plotly 3-D figure: terrain surface, threat cylinders (radius, and radius plus the
    clearance margin), the planned polyline, the smoothed path and the flown track."""
    import plotly.graph_objects as go

    if flown is not None:
        flown = flown[_decimate(len(flown))]
    s = scenario.scale
    margin = scenario.vehicle.threat_margin_m
    threats = [(np.asarray(t.center) * s, t.radius * s, t.level) for t in scenario.threats]
    clouds = [waypoints[:, :2]]
    clouds += [p[:, :2] for p in (smoothed, flown) if p is not None and len(p)]
    clouds += [np.array([c - r - margin, c + r + margin]) for c, r, _ in threats]
    allp = np.concatenate(clouds)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.05 * float((hi - lo).max())
    lo, hi = lo - pad, hi + pad
    xs = np.linspace(lo[0], hi[0], TERRAIN_NODES)
    ys = np.linspace(lo[1], hi[1], TERRAIN_NODES)
    gx, gy = np.meshgrid(xs, ys)
    land = Terrain.of(scenario)
    gz = land(gx, gy)
    heights = [waypoints[:, 2]] + [p[:, 2] for p in (smoothed, flown) if p is not None and len(p)]
    z_top = max(float(np.max(np.concatenate(heights))), float(gz.max())) * 1.05 + 10
    z_low = float(gz.min())

    fig = go.Figure()
    fig.add_trace(
        go.Surface(
            x=xs, y=ys, z=gz, colorscale="Earth", opacity=0.95, name="terrain",
            showscale=True, colorbar={"title": {"text": "terrain (m)"}, "len": 0.6},
            hovertemplate="x %{x:.0f} m<br>y %{y:.0f} m<br>terrain %{z:.0f} m<extra></extra>",
        )
    )  # fmt: skip
    if land.dem is not None:  # real ground: say which DEM the surface is
        fig.update_layout(title={"text": f"terrain: DEM {land.dem.describe()}"})
    _draw_zones(fig, scenario, land)
    _draw_threat_cylinders(fig, threats, margin, z_low, z_top)
    _draw_scene_lines(fig, waypoints, smoothed, flown)
    _scene_layout(fig, scenario.name, hi - lo, z_low, z_top)
    return fig


def _draw_threat_cylinders(
    fig: Any, threats: list[tuple[Array, float, float]], margin: float, z_low: float, z_top: float
) -> None:
    """Each threat (centre, radius, level) as a cylinder from the lowest ground to the
    top of the scene, and fainter at its radius plus the clearance margin."""
    import plotly.graph_objects as go

    for k, (c, r, level) in enumerate(threats):
        for radius, opacity, label in ((r, 0.3, ""), (r + margin, 0.08, " + margin")):
            if label and margin <= 0:
                continue
            x, y, z = _cylinder(float(c[0]), float(c[1]), radius, z_low, z_top)
            fig.add_trace(
                go.Surface(
                    x=x, y=y, z=z, opacity=opacity, showscale=False, name=threat_name(k) + label,
                    colorscale=[[0, "crimson"], [1, "crimson"]], showlegend=False,
                    hovertemplate=f"threat {threat_name(k)}{label}: level {level:g}, "
                    f"radius {radius:.0f} m<extra></extra>",
                )
            )  # fmt: skip


def _draw_scene_lines(
    fig: Any, waypoints: Array, smoothed: Array | None, flown: Array | None
) -> None:
    """The planned waypoints, the smoothed path and the flown trajectory in 3-D."""
    import plotly.graph_objects as go

    lines = [
        ("planned waypoints", waypoints, "lines+markers", "black", 4),
        ("smoothed path", smoothed, "lines", "royalblue", 5),
        ("flown trajectory", flown, "lines", "darkorange", 4),
    ]
    for name, p, mode, colour, width in lines:
        if p is None or not len(p):
            continue
        fig.add_trace(
            go.Scatter3d(
                x=p[:, 0], y=p[:, 1], z=p[:, 2], mode=mode, name=name,
                line={"color": colour, "width": width}, marker={"size": 3, "color": colour},
            )
        )  # fmt: skip


def _scene_layout(fig: Any, name: str, span: Array, z_low: float, z_top: float) -> None:
    """The 3-D scene's axes over `span` (east, north) and z_low to z_top, heights
    exaggerated so relief and climbs read at a glance."""
    top = float(span.max())
    fig.update_layout(
        scene={
            "xaxis": {"title": {"text": "x east (m)"}},
            "yaxis": {"title": {"text": "y north (m)"}},
            "zaxis": {"title": {"text": "altitude AMSL (m)"}, "range": [z_low, z_top]},
            "aspectmode": "manual",
            "aspectratio": {
                "x": float(span[0] / top),
                "y": float(span[1] / top),
                "z": max(0.35, min(1.0, 3 * (z_top - z_low) / top)),
            },
        },
        legend={"x": 0.0, "y": 1.0},
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        height=720,
        title={"text": f"{name}: plan in 3-D"},
    )


# -- the figures seen from above, along the track and over time ------------------------


def _circle(cx: float, cy: float, r: float) -> tuple[Array, Array]:
    theta = np.linspace(0, 2 * np.pi, 97)
    return cx + r * np.cos(theta), cy + r * np.sin(theta)


def _runs(labels: Sequence[str], idx: NDArray[np.intp]) -> dict[str, list[tuple[int, int]]]:
    """For each phase, its runs of samples as (first, last) positions in `idx`, each run
    ending on the first sample of the next phase so that the pieces join."""
    out: dict[str, list[tuple[int, int]]] = {}
    names = [labels[i] for i in idx]
    start = 0
    for k in range(1, len(names) + 1):
        if k == len(names) or names[k] != names[start]:
            out.setdefault(names[start], []).append((start, min(k, len(names) - 1)))
            start = k
    return out


def _draw_zones_from_above(fig: Any, scenario: Scenario) -> None:
    """Each zone's polygon or circle in the plan view, filled lightly (no-fly red, threat
    orange, inclusion green as in 3-D), its name, kind and altitude band in the hover."""
    import plotly.graph_objects as go

    from mission_planner.world.zones import scenario_zones

    colours = {"no_fly": "220,20,60", "threat": "255,140,0", "inclusion": "0,128,0"}
    for k, zone in enumerate(scenario_zones(scenario)):
        if zone.center_m is not None and zone.radius_m is not None:
            x, y = _circle(float(zone.center_m[0]), float(zone.center_m[1]), zone.radius_m)
        else:
            ring = np.vstack([zone.vertices_m, zone.vertices_m[:1]])
            x, y = ring[:, 0], ring[:, 1]
        lo, hi = zone.spec.band_m
        band = "any altitude" if np.isinf(lo) and np.isinf(hi) else f"{lo:g} to {hi:g} m AMSL"
        rgb = colours[zone.spec.kind]
        fill = {} if zone.spec.kind == "inclusion" else {
            "fill": "toself", "fillcolor": f"rgba({rgb},0.10)",
        }  # fmt: skip
        fig.add_trace(go.Scatter(
            x=x, y=y, mode="lines", line={"color": f"rgb({rgb})", "width": 2}, **fill,
            name=f"zone {zone_name(k)}: {zone.spec.label}",
            hovertemplate=f"zone {zone_name(k)}: {html.escape(zone.spec.label)}<br>"
            f"{zone.spec.kind.replace('_', '-')}, {band}<extra></extra>",
        ))  # fmt: skip


def plan_view_figure(
    scenario: Scenario,
    waypoints: Array,
    smoothed: Array | None = None,
    flight: FlightTrack | None = None,
    *,
    spans: Sequence[PhaseSpan] = (),
    takeoff: Takeoff | None = None,
    ending: Ending | None = None,
) -> Any:
    """A plotly 2-D figure, x east and y north in metres on equal axes: the zones, the
    threat circles (and at the clearance margin, dashed), the geofence, home and the
    take-off, the planned waypoints, the smoothed path, the flown track by phase and the
    loiter circle."""
    import plotly.graph_objects as go

    fig = go.Figure()
    _draw_zones_from_above(fig, scenario)
    _draw_threats_from_above(fig, scenario)
    fig.add_trace(go.Scatter(
        x=waypoints[:, 0], y=waypoints[:, 1], mode="lines+markers", name="planned waypoints",
        line={"color": "black", "width": 1}, marker={"size": 7, "color": "black"},
        customdata=np.arange(len(waypoints)),
        hovertemplate="waypoint %{customdata}<br>x %{x:.0f} m, y %{y:.0f} m<extra></extra>",
    ))  # fmt: skip
    if smoothed is not None and len(smoothed):
        fig.add_trace(go.Scatter(
            x=smoothed[:, 0], y=smoothed[:, 1], mode="lines", name="smoothed path",
            line={"color": "royalblue", "width": 2},
        ))  # fmt: skip
    if flight is not None and len(flight.position_m):
        _draw_flown_from_above(fig, flight, spans)
    if ending is not None and ending.center_m is not None:
        _draw_loiter_from_above(fig, ending.center_m, ending)
    _draw_takeoff_from_above(fig, waypoints, takeoff)
    fig.update_layout(
        xaxis={"title": {"text": "x east (m)"}, "constrain": "domain"},
        yaxis={"title": {"text": "y north (m)"}, "scaleanchor": "x", "scaleratio": 1},
        height=720,
        margin={"l": 60, "r": 20, "t": 40, "b": 50},
        legend={"x": 1.01, "y": 1.0},
        title={"text": f"{scenario.name}: plan view"},
    )
    return fig


def _draw_threats_from_above(fig: Any, scenario: Scenario) -> None:
    """Each threat circle, filled as the geofence's exclusion when the mission fences
    them, dashed again at the clearance margin, and labelled T1, T2, ..."""
    import plotly.graph_objects as go

    s = scenario.scale
    margin = scenario.vehicle.threat_margin_m
    threats = [(np.asarray(t.center) * s, t.radius * s, t.level) for t in scenario.threats]
    fence = scenario.mission.fence and bool(threats)
    for k, (c, r, level) in enumerate(threats):
        cx, cy = float(c[0]), float(c[1])
        x, y = _circle(cx, cy, r)
        if fence:
            fig.add_trace(go.Scatter(
                x=x, y=y, mode="lines", fill="toself", fillcolor="rgba(220,20,60,0.12)",
                line={"width": 0}, name="geofence (exclusion, the threat circles)",
                legendgroup="fence", showlegend=k == 0, hoverinfo="skip",
            ))  # fmt: skip
        fig.add_trace(go.Scatter(
            x=x, y=y, mode="lines", line={"color": "crimson", "width": 2},
            name="threat radius", legendgroup="threat", showlegend=k == 0,
            hovertemplate=f"threat {threat_name(k)}: level {level:g}, radius {r:.0f} m"
            "<extra></extra>",
        ))  # fmt: skip
        if margin > 0:
            x, y = _circle(cx, cy, r + margin)
            fig.add_trace(go.Scatter(
                x=x, y=y, mode="lines", line={"color": "crimson", "width": 1, "dash": "dash"},
                name=f"threat radius + margin ({margin:g} m)", legendgroup="margin",
                showlegend=k == 0,
                hovertemplate=f"{threat_name(k)} + margin: {r + margin:.0f} m<extra></extra>",
            ))  # fmt: skip
    if threats:
        fig.add_trace(go.Scatter(
            x=[float(c[0]) for c, _, _ in threats], y=[float(c[1]) for c, _, _ in threats],
            mode="text", text=[threat_name(k) for k in range(len(threats))],
            textfont={"color": "crimson"}, showlegend=False, hoverinfo="skip", name="threats",
        ))  # fmt: skip


def _draw_flown_from_above(fig: Any, flight: FlightTrack, spans: Sequence[PhaseSpan]) -> None:
    """The flown track, one trace per phase when the samples carry their phase (the runs
    of a phase broken between them), decimated keeping the phases' ends."""
    import plotly.graph_objects as go

    pos = flight.position_m
    labels = _sample_labels(flight, spans)
    keep = [b for span in spans for b in (span.first, span.last)]
    idx = _decimate(len(pos), keep)
    if labels is None:
        fig.add_trace(go.Scatter(
            x=pos[idx, 0], y=pos[idx, 1], mode="lines", name="flown track",
            line={"color": "darkorange", "width": 2},
        ))  # fmt: skip
        return
    runs = _runs(labels, idx)
    names = list(runs)
    for name, pieces in runs.items():
        gap = np.full((1, 2), np.nan)  # between the runs of one phase: a break
        parts = [part for a, b in pieces for part in (pos[idx[a : b + 1], :2], gap)]
        xy = np.concatenate(parts)[:-1]
        fig.add_trace(go.Scatter(
            x=xy[:, 0], y=xy[:, 1], mode="lines",
            name=f"flown: {name}",
            line={"color": _phase_colour(name, names), "width": 2.5},
        ))  # fmt: skip


def _draw_loiter_from_above(fig: Any, center_m: tuple[float, float], ending: Ending) -> None:
    """The ending's loiter circle as flown (solid) and as checked (dashed), and its centre."""
    import plotly.graph_objects as go

    cx, cy = center_m
    for radius, label, dash in (
        (ending.radius_flown_m, "as flown", "solid"),
        (ending.radius_checked_m, "as checked", "dash"),
    ):
        if radius is None or radius <= 0:
            continue
        x, y = _circle(cx, cy, radius)
        fig.add_trace(go.Scatter(
            x=x, y=y, mode="lines", name=f"loiter {label} (r {radius:.0f} m)",
            line={"color": "teal" if label == "as flown" else "gray", "width": 1.5,
                  "dash": dash},
        ))  # fmt: skip
    fig.add_trace(go.Scatter(
        x=[cx], y=[cy], mode="markers", name="loiter centre", showlegend=False,
        marker={"symbol": "x", "size": 8, "color": "teal"},
    ))  # fmt: skip


def _draw_takeoff_from_above(fig: Any, waypoints: Array, takeoff: Takeoff | None) -> None:
    """Home (the take-off point), the climb-out and an arrow along the take-off heading."""
    import plotly.graph_objects as go

    fig.add_trace(go.Scatter(
        x=[0.0], y=[0.0], mode="markers", name="take-off point (home)",
        marker={"symbol": "star", "size": 14, "color": "gold", "line": {"color": "black",
                                                                      "width": 1}},
    ))  # fmt: skip
    if takeoff is not None and takeoff.climb_out_enu_m is not None:
        climb = takeoff.climb_out_enu_m
        fig.add_trace(go.Scatter(
            x=climb[:, 0], y=climb[:, 1], mode="lines+markers", name="climb-out",
            line={"color": "seagreen", "width": 2, "dash": "dot"}, marker={"size": 4},
            customdata=climb[:, 2],
            hovertemplate="climb-out: %{customdata:.0f} m AMSL<extra></extra>",
        ))  # fmt: skip
    if takeoff is not None and takeoff.heading_deg is not None:
        length = max(0.08 * float(np.ptp(waypoints[:, :2], axis=0).max()), 50.0)
        h = math.radians(takeoff.heading_deg)  # compass: 0 north, 90 east
        tip = (length * math.sin(h), length * math.cos(h))
        fig.add_trace(go.Scatter(
            x=[0.0, tip[0]], y=[0.0, tip[1]], mode="lines", line={"color": "black", "width": 2},
            name=f"take-off heading {takeoff.heading_deg:.0f} deg",
        ))  # fmt: skip
        fig.add_annotation(
            x=tip[0],
            y=tip[1],
            ax=0.0,
            ay=0.0,
            xref="x",
            yref="y",
            axref="x",
            ayref="y",
            showarrow=True,
            arrowhead=3,
            arrowsize=1.5,
            arrowwidth=2,
            arrowcolor="black",
            text="",
        )


def _distance(points: Array) -> Array:
    """Horizontal distance along a polyline, from its first point."""
    step = np.hypot(*np.diff(points[:, :2], axis=0).T)
    return np.concatenate([[0.0], np.cumsum(step)])


def _planned_at_stations(
    planned: Array, flown: Array, labels: Sequence[str] | None, skip: Sequence[str]
) -> Array | None:
    """The planned altitude beside each flown sample: the z of the nearest station of the
    planned reference, where the flight is on its way along it (not back over an earlier
    part, not past its end, not in the phases `skip`, within STATION_TOLERANCE_M); NaN
    elsewhere. None when too few samples match. Nearest in 3-D: a climb-out that loops
    back over home must not match the ground roll to the start of the path above it."""
    if len(planned) < 2 or len(flown) < 2:
        return None
    d, j = cKDTree(planned).query(flown)
    j = np.asarray(j, dtype=np.intp)
    onward = j == np.maximum.accumulate(j)
    ok = onward & (d <= STATION_TOLERANCE_M)
    at_end = np.flatnonzero(j == len(planned) - 1)
    if at_end.size:
        ok[at_end[0] + 1 :] = False
    if labels is not None:
        ok &= np.array([label not in skip for label in labels])
    if ok.sum() < 2:
        return None
    return np.where(ok, planned[j, 2], np.nan)


def _phase_bands(fig: Any, spans: Sequence[PhaseSpan], x_of: Any) -> None:
    """Each phase as a shaded band with its name, and its start as a dotted line."""
    names = [s.name for s in spans]
    for k, span in enumerate(spans):
        x0, x1 = x_of(span)
        if x0 is None or x1 is None or not x1 > x0:
            continue
        fig.add_vrect(
            x0=x0, x1=x1, fillcolor=_phase_colour(span.name, names), opacity=0.1,
            layer="below", line_width=0, annotation_text=span.name,
            # Alternate heights: the names of short phases side by side would overlap.
            annotation_position="top left" if k % 2 == 0 else "bottom left",
            annotation_font_size=11,
        )  # fmt: skip
        fig.add_vline(x=x0, line_width=1, line_dash="dot", line_color="gray")


def altitude_profile_figure(
    scenario: Scenario,
    smoothed: Array | None = None,
    flight: FlightTrack | None = None,
    *,
    spans: Sequence[PhaseSpan] = (),
    climb_out: Array | None = None,
) -> Any | None:
    """Altitude against horizontal distance flown: the flown altitude, the terrain under
    the track, the minimum height above it (terrain + vehicle.min_agl_m) and the planned
    altitude at the nearest planned station (of the climb-out, when there is one, and the
    smoothed path), the phases as bands. Without a flight, the same along the planned
    path. None when there is neither."""
    if smoothed is not None and climb_out is not None:
        smoothed = np.vstack([climb_out, smoothed])
    skip = ("ending",) if climb_out is not None else ("takeoff", "ending")
    import plotly.graph_objects as go

    terrain = Terrain.of(scenario)
    min_agl = scenario.vehicle.min_agl_m
    fig = go.Figure()
    if flight is not None and len(flight.position_m) >= 2:
        profile = _flown_profile(terrain, flight, spans, smoothed, skip)
    elif smoothed is not None and len(smoothed) >= 2:
        idx = _decimate(len(smoothed))
        profile = _Profile(
            x=_distance(smoothed)[idx],
            under=terrain(smoothed[idx, 0], smoothed[idx, 1]),
            idx=idx,
            x_title="horizontal distance along the planned path (m)",
        )
    else:
        return None
    x, under, z, planned = profile.x, profile.under, profile.z, profile.planned
    heights = [under + min_agl] + [a for a in (z, planned) if a is not None]
    low = float(under.min())
    high = float(np.nanmax(np.concatenate(heights)))
    pad = 0.08 * max(high - low, 10.0)
    fig.add_trace(go.Scatter(
        x=x, y=np.full(len(x), low - pad), mode="lines", line={"width": 0},
        showlegend=False, hoverinfo="skip", name="base",
    ))  # fmt: skip
    fig.add_trace(go.Scatter(
        x=x, y=under, mode="lines", fill="tonexty", fillcolor="rgba(139,115,85,0.35)",
        line={"color": "saddlebrown", "width": 1}, name="terrain under the track",
    ))  # fmt: skip
    fig.add_trace(go.Scatter(
        x=x, y=under + min_agl, mode="lines", line={"color": "red", "width": 1, "dash": "dash"},
        name=f"minimum height (terrain + {min_agl:g} m)",
    ))  # fmt: skip
    if smoothed is not None:
        _draw_planned_profile(fig, profile, smoothed, with_climb_out=climb_out is not None)
    if z is not None and profile.along is not None:
        fig.add_trace(go.Scatter(
            x=x, y=z, mode="lines", line={"color": "darkorange", "width": 2},
            name="flown altitude",
        ))  # fmt: skip
        along = profile.along
        _phase_bands(fig, spans, lambda span: (along[span.first], along[span.last]))
    fig.update_layout(
        xaxis={"title": {"text": profile.x_title}},
        yaxis={"title": {"text": "altitude AMSL (m)"}, "range": [low - pad, high + pad]},
        height=420,
        margin={"l": 60, "r": 20, "t": 40, "b": 110},
        # The legend under the plot, not beside it: the plot as wide as the cross-track
        # error's under it, whose time axis it is read against.
        legend={"orientation": "h", "x": 0.0, "y": -0.18, "yanchor": "top"},
        title={"text": "altitude profile"},
    )
    return fig


@dataclass(frozen=True, kw_only=True)
class _Profile:
    """The altitude profile's samples: horizontal distance `x`, the terrain `under` it,
    the flown altitude `z` and the planned altitude beside it (None along the planned
    path), at the samples `idx` of the flight (or of the planned path), whose whole
    distance flown is `along`."""

    x: Array
    under: Array
    idx: NDArray[np.intp]
    x_title: str
    z: Array | None = None
    planned: Array | None = None
    along: Array | None = None


def _flown_profile(
    terrain: Terrain,
    flight: FlightTrack,
    spans: Sequence[PhaseSpan],
    smoothed: Array | None,
    skip: Sequence[str],
) -> _Profile:
    """The profile along the flight, decimated keeping the phases' ends and the sample
    lowest above the terrain."""
    pos = flight.position_m
    along = _distance(pos)
    labels = _sample_labels(flight, spans)
    ground_all = terrain(pos[:, 0], pos[:, 1])
    keep = [b for span in spans for b in (span.first, span.last)]
    keep.append(int(np.argmin(pos[:, 2] - ground_all)))
    idx = _decimate(len(pos), keep)
    planned = None
    if smoothed is not None:
        sub_labels = None if labels is None else [labels[i] for i in idx]
        planned = _planned_at_stations(smoothed, pos[idx], sub_labels, skip)
    return _Profile(
        x=along[idx],
        under=ground_all[idx],
        idx=idx,
        x_title="horizontal distance flown (m)",
        z=pos[idx, 2],
        planned=planned,
        along=along,
    )


def _draw_planned_profile(
    fig: Any, profile: _Profile, smoothed: Array, *, with_climb_out: bool
) -> None:
    """The planned altitude: along the planned path itself without a flight, at the
    nearest planned station of each flown sample where they match, else on its own
    distance axis."""
    import plotly.graph_objects as go

    if profile.z is None:
        fig.add_trace(go.Scatter(
            x=profile.x, y=smoothed[profile.idx, 2], mode="lines",
            line={"color": "royalblue", "width": 2},
            name="planned (climb-out and smoothed path)" if with_climb_out
            else "planned (smoothed path)",
        ))  # fmt: skip
    elif profile.planned is not None:
        fig.add_trace(go.Scatter(
            x=profile.x, y=profile.planned, mode="lines",
            line={"color": "royalblue", "width": 2, "dash": "dash"},
            name="planned (at the nearest planned station)",
        ))  # fmt: skip
    elif len(smoothed) >= 2:
        sub = _decimate(len(smoothed))
        fig.add_trace(go.Scatter(
            x=_distance(smoothed)[sub], y=smoothed[sub, 2], mode="lines",
            line={"color": "royalblue", "width": 2},
            name="planned (on its own distance axis, not matched to the flight)",
        ))  # fmt: skip


def cross_track_figure(flight: FlightTrack, *, spans: Sequence[PhaseSpan] = ()) -> Any | None:
    """Cross-track error against time, each phase a shaded band with its name; None when
    flight.csv has no times or no cross-track column."""
    import plotly.graph_objects as go

    t, xte = flight.time_s, flight.cross_track_m
    if t is None or xte is None or len(t) < 2 or not np.isfinite(xte).any():
        return None
    keep = [int(np.nanargmax(xte))] + [b for span in spans for b in (span.first, span.last)]
    idx = _decimate(len(t), keep)
    fig = go.Figure(
        go.Scatter(
            x=t[idx], y=xte[idx], mode="lines", name="cross-track error",
            line={"color": "darkorange", "width": 1.5},
        )
    )  # fmt: skip
    _phase_bands(fig, spans, lambda span: (span.start_s, span.end_s))
    fig.update_layout(
        xaxis={"title": {"text": "time (s)"}},
        yaxis={"title": {"text": "cross-track error (m)"}, "rangemode": "tozero"},
        height=360,
        margin={"l": 60, "r": 20, "t": 40, "b": 50},
        title={"text": "cross-track error"},
        showlegend=False,
    )
    return fig


def convergence_figure(plan: PlanDocument) -> Any | None:
    import plotly.graph_objects as go

    history = plan.history
    if not history:
        return None
    violation = plan.history_violation or (0.0,) * len(history)
    cost = [c if v <= 1e-9 else None for c, v in zip(history, violation, strict=False)]
    fig = go.Figure(
        go.Scatter(x=list(range(1, len(cost) + 1)), y=cost, mode="lines", name="best cost")
    )
    fig.update_layout(
        xaxis={"title": {"text": "generation"}},
        yaxis={"title": {"text": "best feasible cost"}},
        height=320,
        margin={"l": 60, "r": 20, "t": 30, "b": 50},
        title={"text": "convergence"},
    )
    return fig


# -- tables ------------------------------------------------------------------------------


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.6g}"
    if value is None:
        return "-"
    return str(value)


def _table(headers: list[str], rows: list[list[Any]], *, classes: list[str] | None = None) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = []
    for i, row in enumerate(rows):
        cls = f' class="{classes[i]}"' if classes and classes[i] else ""
        cells = "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row)
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _plan_tables(plan: PlanDocument) -> str:
    out = []
    summary: list[list[Any]] = [
        ["scenario", plan.scenario],
        ["algorithm", plan.algorithm],
        ["seed", plan.seed],
        ["cost", plan.cost],
        ["feasible", plan.feasible],
        ["violation", plan.violation],
        ["evaluations", plan.evaluations],
        ["generations", plan.generations],
        ["planning wall time (s)", plan.wall_time_s],
        ["message", plan.message],
    ]
    shown = [r for r in summary if r[1] is not None]
    out.append("<h2>Plan</h2>" + _table(["item", "value"], shown))
    terms = plan.cost_terms
    weights = plan.scenario_spec.weights.model_dump()
    if terms:
        rows = []
        for name, value in terms.items():
            w = weights.get(name)
            rows.append([name, value, w, None if w is None else w * value])
        out.append(
            "<h2>Cost terms</h2>"
            + _table(["term", "value (map units)", "weight", "weighted"], rows)
        )
    violations = plan.violations
    if violations:
        rows = [[k, v, "met" if v <= 1e-9 else "VIOLATED"] for k, v in violations.items()]
        out.append(
            "<h2>Planner constraints</h2>"
            + _table(
                ["constraint", "shortfall", "result"],
                rows,
                classes=["" if r[2] == "met" else "fail" for r in rows],
            )
        )
    return "\n".join(out)


def check_margin(check: dict[str, Any]) -> tuple[float | None, float | None]:
    """A check's slack (positive inside its limit, negative beyond it, in the check's
    unit: its `margin` when it has one, else from value, limit and the quantity's sense)
    and that slack as a fraction of the limit (None for a limit of zero)."""
    value, limit = _number(check.get("value")), _number(check.get("limit"))
    slack = _number(check.get("margin"))
    if slack is None:
        sense = QUANTITIES.get(str(check.get("quantity")), (None, None))[1]
        if value is None or limit is None or sense is None:
            return None, None
        slack = limit - value if sense == "max" else value - limit
    fraction = slack / abs(limit) if limit is not None and limit != 0 else None
    return slack, fraction


def _blocking(check: dict[str, Any]) -> bool:
    """A failed check that makes the plan not flyable: not a `severity: note` (which says
    what, say, a failsafe would cross, without refusing the plan)."""
    return not check.get("passed") and check.get("severity", "check") == "check"


def _checks_table(checks: Sequence[dict[str, Any]]) -> str:
    """The checks, failures first, then tightest first (by slack over limit); failures,
    notes over their limit and passes within TIGHT_FRACTION of it in view, the other
    passes folded away."""

    def key(c: dict[str, Any]) -> tuple[bool, float]:
        slack, fraction = check_margin(c)
        tightness = fraction if fraction is not None else slack
        return not _blocking(c), math.inf if tightness is None else tightness

    shown: list[list[Any]] = []
    shown_classes: list[str] = []
    folded: list[list[Any]] = []
    for c in sorted(checks, key=key):
        slack, fraction = check_margin(c)
        quantity = str(c.get("quantity"))
        if c.get("threat") is not None:
            quantity += f" {subject_name(quantity, int(c['threat']))}"
        # A pass at or just over the limit (within the checks' tolerance) is tight too.
        tight = fraction is not None and fraction < TIGHT_FRACTION
        if _blocking(c):
            result, cls = "FAIL", "fail"
        elif not c.get("passed"):
            result, cls = str(c.get("severity", "warning")).upper(), "warn"
        elif tight:
            result, cls = "pass (tight)", "warn"
        else:
            result, cls = "pass", ""
        row = [
            c.get("kind"), c.get("index"), quantity, c.get("value"), c.get("limit"),
            c.get("unit"), slack, None if fraction is None else f"{100 * fraction:+.1f} %",
            result,
        ]  # fmt: skip
        if cls:
            shown.append(row)
            shown_classes.append(cls)
        else:
            folded.append(row)
    headers = ["kind", "index", "quantity", "value", "limit", "unit", "margin",
               "margin / limit", "result"]  # fmt: skip
    # Counted as `uavplan check` and `batch` count them: the checks that block the plan,
    # then the notes beside them.
    failed = sum(1 for c in checks if _blocking(c))
    notes = [c for c in checks if c.get("severity") == "note"]
    total = len(checks) - len(notes)
    over = sum(1 for c in notes if not c.get("passed"))
    verdict = f"all {total} checks pass" if not failed else f"{failed} of {total} checks FAIL"
    if notes:
        verdict += f"; {len(notes)} notes, {over} over the limit"
    out = [
        f"<h2>Flyability checks ({verdict})</h2>",
        '<p class="note">tightest first: margin is the room left to the limit (negative '
        f"beyond it); passes within {100 * TIGHT_FRACTION:g} % of their limit stay in view; "
        "a NOTE is over its limit without making the plan unflyable</p>",
    ]
    if shown:
        out.append(_table(headers, shown, classes=shown_classes))
    else:
        out.append('<p class="note">no failures, notes or tight passes</p>')
    if folded:
        out.append(
            f'<details class="passes"><summary>{len(folded)} passing checks with room to '
            "spare</summary>" + _table(headers, folded) + "</details>"
        )
    return "\n".join(out)


def _stat(record: Any, name: str) -> float | None:
    return _number(record.get(name)) if isinstance(record, dict) else None


def _phase_table(phases: list[dict[str, Any]], required_agl_m: float | None) -> str:
    """validation.json's per-phase metrics, a row per phase."""
    headers = ["phase", "start (s)", "end (s)", "duration (s)", "XTE mean (m)", "XTE p95 (m)",
               "XTE max (m)", "alt. error mean (m)", "alt. error max (m)", "min AGL (m)",
               "s inside threats", "max penetration (m)", "fence breaches"]  # fmt: skip
    rows, classes = [], []
    for p in phases:
        xte, alt = p.get("cross_track_error_m"), p.get("altitude_error_m")
        start, end = float(p["start_s"]), float(p["end_s"])
        agl = _number(p.get("min_agl_m"))
        inside = _number(p.get("seconds_inside_threats"))
        breaches = p.get("fence_breaches")
        rows.append([
            p["name"], start, end, end - start, _stat(xte, "mean"), _stat(xte, "p95"),
            _stat(xte, "max"), _stat(alt, "mean"), _stat(alt, "max"), agl, inside,
            _number(p.get("max_penetration_m")),
            breaches if isinstance(breaches, int) and not isinstance(breaches, bool) else None,
        ])  # fmt: skip
        bad = (
            (inside or 0) > 0
            or (isinstance(breaches, int) and breaches > 0)
            # On the ground for part of the take-off: its minimum AGL is the runway's.
            or (
                p["name"] != "takeoff"
                and agl is not None
                and required_agl_m is not None
                and agl < required_agl_m
            )
        )
        classes.append("fail" if bad else "")
    return "<h2>Flight by phase</h2>" + _table(headers, rows, classes=classes)


def _validation_table(validation: dict[str, Any]) -> str:
    rows: list[list[Any]] = [["passed", validation.get("passed")]]
    for f in validation.get("failures") or []:
        rows.append(["failure", f])

    def flatten(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                flatten(f"{prefix}.{k}" if prefix else k, v)
        elif not isinstance(value, list):
            rows.append([prefix, value])

    for key, value in validation.items():
        if key in ("format_version", "passed", "failures", "waypoints", "simulation"):
            continue
        flatten(key, value)
    classes = ["fail" if r[0] == "failure" or r == ["passed", False] else "" for r in rows]
    return "<h2>Flight (JSBSim) metrics</h2>" + _table(["metric", "value"], rows, classes=classes)


# -- the page ----------------------------------------------------------------------------

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px;
       color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.4em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f2f2f2; } tr.fail td { background: #fde2e2; }
tr.warn td { background: #fff4d6; }
details.passes summary { cursor: pointer; color: #444; margin: 0.4em 0; }
.note { color: #666; font-size: 0.9em; }
"""


def render_report(
    plan: PlanDocument,
    scenario: Scenario,
    *,
    validation: dict[str, Any] | None = None,
    flight: FlightTrack | None = None,
    takeoff: Any = None,
    notes: list[str] | None = None,
) -> str:
    """The report page as one HTML string (plotly.js embedded once). `takeoff` is
    plan.json's raw `takeoff` record; what a run directory lacks is left out."""
    import plotly.io as pio

    waypoints = plan.waypoints
    smoothed = _smoothed_path(plan, scenario, waypoints)
    notes = list(notes or [])
    if smoothed is None:
        notes.append("the smoothed path could not be built for these waypoints")
    records = phase_records(validation)
    if validation is not None and validation.get("phases") and records is None:
        notes.append(
            "validation.json: 'phases' is not a list of {name, start_s, end_s, ...}: "
            "the phases are not shown"
        )
    spans = phase_spans(records, flight) if flight is not None else []
    ending = ending_of(None if validation is None else validation.get("ending"))
    take_off = takeoff_of(takeoff)
    if takeoff is not None and take_off is None:
        notes.append("plan.json: the 'takeoff' record has no heading_deg or climb_out_enu_m")
    figures = _report_figures(
        scenario, waypoints, smoothed, flight, spans=spans, takeoff=take_off, ending=ending
    )
    history = convergence_figure(plan)
    config = {"displaylogo": False, "responsive": True}

    def div(name: str, figure: Any, first: bool) -> str:
        return str(
            pio.to_html(
                figure, include_plotlyjs=first, full_html=False, config=config,
                div_id=f"figure-{name}",
            )
        )  # fmt: skip

    parts = [div(name, f, i == 0) for i, (name, f) in enumerate(figures)]
    title = f"uavplan report: {plan.scenario or scenario.name}"
    verdict = "feasible" if plan.feasible else "NOT feasible"
    if validation is not None:
        verdict += ", flight " + ("passed" if validation.get("passed") else "FAILED")
    sections = list(parts)
    if plan.checks:
        sections.append(_checks_table([c.model_dump() for c in plan.checks]))
    if records is not None:
        sections.append(_phase_table(records, _number(validation and validation.get(
            "required_min_agl_m"))))  # fmt: skip
    sections.append(_plan_tables(plan))
    if validation is not None:
        sections.append(_validation_table(validation))
    if history is not None:
        sections.append(div("convergence", history, False))
    note_html = "".join(f'<p class="note">{html.escape(n)}</p>' for n in notes)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"<h1>{html.escape(title)}</h1>\n<p>{html.escape(verdict)}; "
        f"{html.escape(plan.algorithm or '')} seed {plan.seed}"
        f"</p>\n{note_html}\n" + "\n".join(sections) + "\n</body>\n</html>\n"
    )


def _report_figures(
    scenario: Scenario,
    waypoints: Array,
    smoothed: Array | None,
    flight: FlightTrack | None,
    *,
    spans: Sequence[PhaseSpan],
    takeoff: Takeoff | None,
    ending: Ending | None,
) -> list[tuple[str, Any]]:
    """The page's figures in order, each with its name: the 3-D scene, the plan view, and
    the altitude profile and the cross-track chart where there is what they draw."""
    flown = None if flight is None else flight.position_m
    figures: list[tuple[str, Any]] = [("scene", scene_figure(scenario, waypoints, smoothed, flown))]
    figures.append((
        "plan-view",
        plan_view_figure(
            scenario, waypoints, smoothed, flight, spans=spans, takeoff=takeoff, ending=ending
        ),
    ))  # fmt: skip
    profile = altitude_profile_figure(
        scenario, smoothed, flight, spans=spans,
        climb_out=None if takeoff is None else takeoff.climb_out_enu_m,
    )  # fmt: skip
    if profile is not None:
        figures.append(("altitude-profile", profile))
    if flight is not None:
        xte = cross_track_figure(flight, spans=spans)
        if xte is not None:
            figures.append(("cross-track", xte))
    return figures


def write_report(out_dir: str | os.PathLike[str]) -> Path:
    """Read DIR/plan.json (and DIR/validation.json, DIR/flight.csv when both are there)
    and write DIR/report.html atomically. Returns its path."""
    out = input_directory(out_dir, what="the run directory (the --out of 'uavplan plan')")
    output_file(out / REPORT_NAME)  # refused before anything is read or drawn
    plan = read_plan_json(out / "plan.json")
    takeoff = None if plan.takeoff is None else plan.takeoff.model_dump(mode="json")
    scenario = plan.scenario_spec
    validation = flight = None
    notes = []
    v_path, f_path = out / "validation.json", out / "flight.csv"
    # Anything by those names counts as there (a dangling link, a FIFO): the reader names it.
    v_there, f_there = os.path.lexists(v_path), os.path.lexists(f_path)
    if v_there and f_there:
        # Read through its model (a wrong version or field is exit 2), drawn from its data.
        validation = read_validation_json(v_path).model_dump(mode="json")
        flight = read_flight_track(f_path)
    elif v_there or f_there:
        present = v_path if v_there else f_path
        notes.append(f"{present.name} found without its partner: the flight is not shown")
    page = render_report(
        plan, scenario, validation=validation, flight=flight, takeoff=takeoff, notes=notes
    )
    return write_text_atomic(out / REPORT_NAME, page)
