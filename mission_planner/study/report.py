"""DIR/report.html: one self-contained page (plotly's JavaScript embedded, works offline)
showing a plan in 3-D over its terrain and threats, with its flight when there is one,
and the cost terms, checks and flight metrics as tables."""

from __future__ import annotations

import csv
import html
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.errors import MissionFileError
from mission_planner.fileio import write_text_atomic
from mission_planner.mission.plan_file import PlanDocument, read_plan_json
from mission_planner.planning.scenario import Scenario
from mission_planner.planning.terrain import Terrain

Array = NDArray[np.float64]

REPORT_NAME = "report.html"
TERRAIN_NODES = 90  # per side of the terrain surface: detail enough, a page of modest size
_FLIGHT_COLUMNS = ("x_m", "y_m", "z_m")


# -- reading the run directory -------------------------------------------------------


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise MissionFileError(f"cannot read: {exc.strerror}", path=str(path)) from None
    except json.JSONDecodeError as exc:
        raise MissionFileError(
            f"line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}", path=str(path)
        ) from None
    if not isinstance(data, dict):
        raise MissionFileError("expected a JSON object", path=str(path))
    return data


def read_flight_csv(path: str | os.PathLike[str]) -> Array:
    """The flown positions (x_m, y_m, z_m) of a flight.csv written by `uavplan validate`."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(f"cannot read: {exc.strerror}", path=source) from None
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        raise MissionFileError("empty file: expected a header row", path=source)
    missing = [c for c in _FLIGHT_COLUMNS if c not in header]
    if missing:
        raise MissionFileError(
            f"header lacks column(s) {', '.join(missing)} (found {', '.join(header)})",
            path=source,
        )
    cols = [header.index(c) for c in _FLIGHT_COLUMNS]
    rows = []
    for number, row in enumerate(reader, start=2):
        if not row:
            continue
        try:
            rows.append([float(row[c]) for c in cols])
        except (ValueError, IndexError):
            raise MissionFileError(
                f"line {number}: expected numbers in columns {', '.join(_FLIGHT_COLUMNS)}",
                path=source,
            ) from None
    points = np.asarray(rows, dtype=float).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise MissionFileError("positions must be finite numbers", path=source)
    return points


def _smoothed_path(plan: PlanDocument, scenario: Scenario, waypoints: Array) -> Array | None:
    """plan.json's `path_enu_m`, else the waypoints smoothed here; None if not flyable."""
    if plan.path is not None:
        return plan.path
    from mission_planner.path.flyable import smooth_path

    try:
        return smooth_path(waypoints, scenario).points_enu_m
    except (ValueError, ArithmeticError):
        return None  # e.g. a leg too short for its fillets: the polyline is still shown


# -- the 3-D figure --------------------------------------------------------------------


def _cylinder(cx: float, cy: float, r: float, z0: float, z1: float) -> tuple[Array, ...]:
    theta = np.linspace(0, 2 * np.pi, 48)
    th, zz = np.meshgrid(theta, np.array([z0, z1]))
    return cx + r * np.cos(th), cy + r * np.sin(th), zz


def scene_figure(
    scenario: Scenario,
    waypoints: Array,
    smoothed: Array | None = None,
    flown: Array | None = None,
) -> Any:
    """A plotly 3-D figure: terrain surface, threat cylinders (radius, and radius plus the
    clearance margin), the planned polyline, the smoothed path and the flown track."""
    import plotly.graph_objects as go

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
    gz = Terrain.of(scenario)(gx, gy)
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
    for k, (c, r, level) in enumerate(threats):
        for radius, opacity, label in ((r, 0.3, ""), (r + margin, 0.08, " + margin")):
            if label and margin <= 0:
                continue
            x, y, z = _cylinder(float(c[0]), float(c[1]), radius, z_low, z_top)
            fig.add_trace(
                go.Surface(
                    x=x, y=y, z=z, opacity=opacity, showscale=False, name=f"T{k + 1}{label}",
                    colorscale=[[0, "crimson"], [1, "crimson"]], showlegend=False,
                    hovertemplate=f"threat T{k + 1}{label}: level {level:g}, "
                    f"radius {radius:.0f} m<extra></extra>",
                )
            )  # fmt: skip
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
    span = hi - lo
    top = float(span.max())
    fig.update_layout(
        scene={
            "xaxis": {"title": {"text": "x east (m)"}},
            "yaxis": {"title": {"text": "y north (m)"}},
            "zaxis": {"title": {"text": "altitude AMSL (m)"}, "range": [z_low, z_top]},
            # Heights exaggerated so relief and climbs read at a glance.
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
        title={"text": f"{scenario.name}: plan in 3-D"},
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
    out.append("<h2>Plan</h2>" + _table(["", ""], [r for r in summary if r[1] is not None]))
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
    checks = plan.checks
    if checks:
        rows, classes = [], []
        for c in checks:
            quantity = str(c.get("quantity"))
            if c.get("threat") is not None:
                quantity += f"[{c['threat']}]"
            rows.append(
                [
                    c.get("kind"),
                    c.get("index"),
                    quantity,
                    c.get("value"),
                    c.get("limit"),
                    c.get("unit"),
                    "pass" if c.get("passed") else "FAIL",
                ]
            )
            classes.append("" if c.get("passed") else "fail")
        failed = sum(1 for c in checks if not c.get("passed"))
        verdict = f"all {len(checks)} pass" if not failed else f"{failed} of {len(checks)} FAIL"
        out.append(
            f"<h2>Flyability checks ({verdict})</h2>"
            + _table(
                ["kind", "index", "quantity", "value", "limit", "unit", "result"],
                rows,
                classes=classes,
            )
        )
    return "\n".join(out)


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
        if key in ("passed", "failures", "waypoints", "simulation"):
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
.note { color: #666; font-size: 0.9em; }
"""


def render_report(
    plan: PlanDocument,
    scenario: Scenario,
    *,
    validation: dict[str, Any] | None = None,
    flown: Array | None = None,
    notes: list[str] | None = None,
) -> str:
    """The report page as one HTML string (plotly.js embedded once)."""
    import plotly.io as pio

    waypoints = plan.waypoints
    smoothed = _smoothed_path(plan, scenario, waypoints)
    notes = list(notes or [])
    if smoothed is None:
        notes.append("the smoothed path could not be built for these waypoints")
    figures = [scene_figure(scenario, waypoints, smoothed, flown)]
    history = convergence_figure(plan)
    if history is not None:
        figures.append(history)
    config = {"displaylogo": False, "responsive": True}
    parts = [
        pio.to_html(
            f, include_plotlyjs=(i == 0), full_html=False, config=config, div_id=f"figure-{i}"
        )
        for i, f in enumerate(figures)
    ]
    title = f"uavplan report: {plan.scenario or scenario.name}"
    verdict = "feasible" if plan.feasible else "NOT feasible"
    if validation is not None:
        verdict += ", flight " + ("passed" if validation.get("passed") else "FAILED")
    sections = [parts[0], _plan_tables(plan)]
    if validation is not None:
        sections.append(_validation_table(validation))
    sections += parts[1:]
    note_html = "".join(f'<p class="note">{html.escape(n)}</p>' for n in notes)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"<h1>{html.escape(title)}</h1>\n<p>{html.escape(verdict)}; "
        f"{html.escape(plan.algorithm or '')} seed {plan.seed}"
        f"</p>\n{note_html}\n" + "\n".join(sections) + "\n</body>\n</html>\n"
    )


def write_report(out_dir: str | os.PathLike[str]) -> Path:
    """Read DIR/plan.json (and DIR/validation.json, DIR/flight.csv when both are there)
    and write DIR/report.html atomically. Returns its path."""
    out = Path(out_dir)
    if not out.is_dir():
        raise MissionFileError(
            "not a directory (expected the --out of 'uavplan plan')", path=str(out)
        )
    plan_path = out / "plan.json"
    plan = read_plan_json(plan_path)
    scenario = plan.scenario_spec
    validation = flown = None
    notes = []
    v_path, f_path = out / "validation.json", out / "flight.csv"
    if v_path.exists() and f_path.exists():
        validation = _read_json(v_path)
        flown = read_flight_csv(f_path)
    elif v_path.exists() or f_path.exists():
        present = v_path if v_path.exists() else f_path
        notes.append(f"{present.name} found without its partner: the flight is not shown")
    page = render_report(plan, scenario, validation=validation, flown=flown, notes=notes)
    return write_text_atomic(out / REPORT_NAME, page)
