"""The comparison's figures (matplotlib, Agg): convergence curves, the best paths over the
terrain and threats in plan view, and the same paths in 3-D from several angles."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

try:
    import matplotlib
except ImportError as error:  # an extra: the runtime install plans, flies and reports without it
    raise ImportError(
        "the comparison's figures need matplotlib, which is not installed: "
        'pip install "uavplan[figures]"'
    ) from error

matplotlib.use("Agg")  # files only, never a window: works headless and in worker processes

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mission_planner.fileio import FileSet, file_set
from mission_planner.planning.cost import Problem
from mission_planner.study.experiments import LABELS, Comparison, best_run, convergence_curves
from mission_planner.world.scenario import Scenario, threat_name
from mission_planner.world.terrain import Terrain

Array = NDArray[np.float64]

COLOURS = {"de": "tab:blue", "cde": "tab:red", "scipy-de": "tab:green", "cmaes": "tab:purple"}
VIEWS_3D = ((30, -60), (55, -130), (12, 20), (88, -90))  # (elevation, azimuth) in degrees


# What `compare` draws into its --out.
FIGURE_FILES = ("convergence.png", "paths_xy.png", "paths_3d.png")


def _png(fig: Figure, dpi: int) -> Callable[[Path], None]:
    def write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")

    return write


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 130) -> Path:
    """Save as PNG atomically, through the output door (fileio.file_set): never a
    half-written image, never over a device or a directory."""
    target = Path(path)
    try:
        with file_set(target.parent, [target.name]) as files:
            files.stage_with(target.name, _png(fig, dpi))
    finally:
        plt.close(fig)
    return target


def best_paths(comparison: Comparison) -> dict[str, Array]:
    """Each algorithm's best path, (n + 2, 3) metres: its best run's waypoints, or its
    genes decoded by the paper encoding when the run has none (an older compare.json)."""
    encoding = Problem.from_scenario(comparison.scenario).encoding
    paths = {}
    for s in comparison.summaries:
        run = best_run(s)
        if run.waypoints_enu_m:
            paths[s.algorithm] = np.asarray(run.waypoints_enu_m, dtype=float)
        else:
            paths[s.algorithm] = encoding.decode(np.asarray(run.genes))
    return paths


def convergence_figure(comparison: Comparison) -> Figure:
    """Median best feasible cost with its interquartile band, against generation and
    against evaluations (the paper's Fig. 3, and its fair counterpart)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), sharey=True)
    top = max(r.history_evaluations[-1] for s in comparison.summaries for r in s.runs)
    grid = np.linspace(0, top, 500)
    for s in comparison.summaries:
        colour = COLOURS.get(s.algorithm, "black")
        label = LABELS.get(s.algorithm, s.algorithm)
        for ax, axis in zip(axes, ("generation", "evaluations"), strict=True):
            x, q25, q50, q75 = convergence_curves(s.runs, axis=axis, grid=grid)
            ax.plot(x, q50, color=colour, label=label, lw=1.6)
            ax.fill_between(x, q25, q75, color=colour, alpha=0.18, lw=0)
    b = comparison.budget
    mode = "equal generations" if b.evaluations is None else f"budget {b.evaluations} evaluations"
    axes[0].set_xlabel("generation")
    axes[1].set_xlabel("evaluations")
    axes[0].set_ylabel("best feasible cost (median, IQR band)")
    drawn = np.concatenate([line.get_ydata() for ax in axes for line in ax.get_lines()])
    for ax in axes:
        ax.grid(alpha=0.3)
        if np.any(np.isfinite(drawn) & (drawn > 0)):
            ax.set_yscale("log")
    axes[0].legend()
    fig.suptitle(
        f"{comparison.scenario.name}: convergence over {len(comparison.seeds)} seeds ({mode})"
    )
    return fig


def _terrain_grid(scenario: Scenario, lo: Array, hi: Array, n: int = 160) -> tuple[Array, ...]:
    xs = np.linspace(lo[0], hi[0], n)
    ys = np.linspace(lo[1], hi[1], n)
    gx, gy = np.meshgrid(xs, ys)
    return gx, gy, Terrain.of(scenario)(gx, gy)


def _extent(scenario: Scenario, paths: dict[str, Array]) -> tuple[Array, Array]:
    s = scenario.scale
    pts = [np.asarray([scenario.start[:2], scenario.goal[:2]]) * s]
    pts += [p[:, :2] for p in paths.values()]
    for t in scenario.threats:
        c = np.asarray(t.center) * s
        r = (t.radius * s) + scenario.vehicle.threat_margin_m
        pts.append(np.array([c - r, c + r]))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.05 * (hi - lo).max()
    return lo - pad, hi + pad


def paths_xy_figure(scenario: Scenario, paths: dict[str, Array], *, title: str = "") -> Figure:
    """Plan view: terrain contours, threat circles (radius, and radius + margin dashed),
    start, goal and each algorithm's best path (the paper's Fig. 2). Axes in km."""
    lo, hi = _extent(scenario, paths)
    gx, gy, gz = _terrain_grid(scenario, lo, hi)
    fig, ax = plt.subplots(figsize=(8, 8))
    km = 1e-3
    filled = ax.contourf(gx * km, gy * km, gz, levels=18, cmap="terrain", alpha=0.75)
    ax.contour(gx * km, gy * km, gz, levels=18, colors="k", linewidths=0.3, alpha=0.4)
    fig.colorbar(filled, ax=ax, shrink=0.75, label="terrain altitude AMSL (m)")
    s = scenario.scale
    margin = scenario.vehicle.threat_margin_m
    for k, t in enumerate(scenario.threats):
        cx, cy = t.center[0] * s * km, t.center[1] * s * km
        r = t.radius * s * km
        ax.add_patch(plt.Circle((cx, cy), r, color="crimson", alpha=0.25, lw=0))
        ax.add_patch(plt.Circle((cx, cy), r, color="crimson", fill=False, lw=1.2))
        if margin > 0:
            ax.add_patch(
                plt.Circle((cx, cy), r + margin * km, color="crimson", fill=False, lw=0.8, ls="--")
            )
        ax.text(
            cx, cy, f"{threat_name(k)}\nlevel {t.level:g}", ha="center", va="center", fontsize=8
        )
    for name, p in paths.items():
        ax.plot(
            p[:, 0] * km,
            p[:, 1] * km,
            "-o",
            ms=3,
            lw=1.8,
            color=COLOURS.get(name, "black"),
            label=LABELS.get(name, name),
        )
    start = np.asarray(scenario.start[:2]) * s * km
    goal = np.asarray(scenario.goal[:2]) * s * km
    ax.plot(*start, "k^", ms=10, label="start")
    ax.plot(*goal, "k*", ms=13, label="goal")
    ax.set_aspect("equal")
    ax.set_xlim(lo[0] * km, hi[0] * km)
    ax.set_ylim(lo[1] * km, hi[1] * km)
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or f"{scenario.name}: best path of each algorithm")
    return fig


def _cylinder(cx: float, cy: float, r: float, z0: float, z1: float) -> tuple[Array, ...]:
    theta = np.linspace(0, 2 * np.pi, 40)
    z = np.array([z0, z1])
    th, zz = np.meshgrid(theta, z)
    return cx + r * np.cos(th), cy + r * np.sin(th), zz


def paths_3d_figure(scenario: Scenario, paths: dict[str, Array], *, title: str = "") -> Figure:
    """The best paths over the terrain surface and the threat cylinders, from the angles
    in VIEWS_3D (the paper's Figs. 4-7). Horizontal axes in km, altitude in m."""
    lo, hi = _extent(scenario, paths)
    gx, gy, gz = _terrain_grid(scenario, lo, hi, n=60)
    km = 1e-3
    s = scenario.scale
    top = max([float(p[:, 2].max()) for p in paths.values()] + [float(gz.max())]) * 1.05
    fig = plt.figure(figsize=(13, 11))
    for i, (elev, azim) in enumerate(VIEWS_3D):
        ax: Any = fig.add_subplot(2, 2, i + 1, projection="3d")
        ax.plot_surface(
            gx * km, gy * km, gz, cmap="terrain", alpha=0.55, linewidth=0, antialiased=False
        )
        for t in scenario.threats:
            x, y, z = _cylinder(
                t.center[0] * s * km, t.center[1] * s * km, t.radius * s * km, gz.min(), top
            )
            ax.plot_surface(x, y, z, color="crimson", alpha=0.15, linewidth=0)
        for name, p in paths.items():
            ax.plot(
                p[:, 0] * km,
                p[:, 1] * km,
                p[:, 2],
                "-o",
                ms=2,
                lw=2,
                color=COLOURS.get(name, "black"),
                label=LABELS.get(name, name),
            )
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x east (km)")
        ax.set_ylabel("y north (km)")
        ax.set_zlabel("altitude (m)")
        ax.set_zlim(gz.min(), top)
        ax.set_title(f"elevation {elev}°, azimuth {azim}°", fontsize=9)
        if i == 0:
            ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(title or f"{scenario.name}: best paths in 3-D")
    fig.tight_layout()
    return fig


def stage_figures(files: FileSet, comparison: Comparison, *, dpi: int = 130) -> list[Path]:
    """convergence.png, paths_xy.png and paths_3d.png staged in `files`, a set that names
    FIGURE_FILES (compare's, beside compare.json); the paths as named."""
    paths = best_paths(comparison)
    figures = (
        ("convergence.png", lambda: convergence_figure(comparison)),
        ("paths_xy.png", lambda: paths_xy_figure(comparison.scenario, paths)),
        ("paths_3d.png", lambda: paths_3d_figure(comparison.scenario, paths)),
    )
    staged = []
    for name, draw in figures:
        fig = draw()
        try:
            staged.append(files.stage_with(name, _png(fig, dpi)))
        finally:
            plt.close(fig)
    return staged


def write_figures(comparison: Comparison, out_dir: str | os.PathLike[str]) -> list[Path]:
    """DIR/convergence.png, DIR/paths_xy.png and DIR/paths_3d.png, as one set."""
    with file_set(out_dir, FIGURE_FILES) as files:
        written = stage_figures(files, comparison)
    return written
