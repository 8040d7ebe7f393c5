"""Validation outputs: DIR/validation.json and DIR/flight.csv, each written atomically;
and the reference path a flight is scored against (plan.json's, or the mission smoothed)."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flightsim.autopilot import PHASES
from flightsim.fly import FlightLog
from flightsim.score import ValidationReport
from mission_planner.errors import MissionFileError
from mission_planner.fileio import file_set
from mission_planner.path.flyable import smooth_path
from mission_planner.world.scenario import Scenario

FLIGHT_CSV_COLUMNS = (
    "time_s",
    "latitude_deg",
    "longitude_deg",
    "altitude_m",
    "x_m",
    "y_m",
    "z_m",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "airspeed_m_s",
    "throttle",
    "cross_track_error_m",
    "phase",
)


def reference_path(
    scenario: Scenario, waypoints_m: NDArray[np.float64], plan: dict[str, Any] | None = None
) -> NDArray[np.float64]:
    """plan.json's smoothed `path_enu_m` when it has one, else `waypoints_m` smoothed by
    the project's own smoothing (`mission_planner.path.flyable.smooth_path`): either way
    the path the checks verified and the flight's guidance follows."""
    if plan is not None and "path_enu_m" in plan:
        path = np.asarray(plan["path_enu_m"], dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 2 or not np.isfinite(path).all():
            raise MissionFileError("expected a list of [x, y, z] points", field="path_enu_m")
        return path
    return smooth_path(waypoints_m, scenario).points_enu_m


def flight_csv(log: FlightLog, report: ValidationReport) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(FLIGHT_CSV_COLUMNS)
    columns = (
        log.time_s,
        log.latitude_deg,
        log.longitude_deg,
        log.altitude_m,
        log.position_m[:, 0],
        log.position_m[:, 1],
        log.position_m[:, 2],
        log.roll_deg,
        log.pitch_deg,
        log.yaw_deg,
        log.airspeed_m_s,
        log.throttle,
        report.cross_track_m,
    )
    formats = ("%.3f", "%.8f", "%.8f", "%.2f", "%.2f", "%.2f", "%.2f",
               "%.2f", "%.2f", "%.2f", "%.2f", "%.3f", "%.2f")  # fmt: skip
    phases = (
        [PHASES[int(k)] for k in log.phase_index]
        if log.phase_index is not None
        else ["legs"] * len(log.time_s)
    )
    for row, phase in zip(zip(*columns, strict=True), phases, strict=True):
        writer.writerow([*(f % v for f, v in zip(formats, row, strict=True)), phase])
    return buffer.getvalue()


# What a validation flight writes into its --out, validation.json last (it names the rest).
VALIDATION_FILES = ("flight.csv", "validation.json")


def write_validation(
    out_dir: str | os.PathLike[str],
    log: FlightLog,
    report: ValidationReport,
    *,
    field: str | None = None,
    **added: Any,
) -> tuple[Path, Path]:
    """DIR/validation.json (the report's document, `ValidationReport.document`, with the
    keys `added`) and DIR/flight.csv, as one set (fileio.file_set: both new, or both as
    they were). `field`: the option naming DIR."""
    document = report.document(**added)  # built before anything is staged: a bug is no file
    with file_set(out_dir, VALIDATION_FILES, field=field) as files:
        csv_path = files.stage("flight.csv", flight_csv(log, report))
        json_path = files.stage("validation.json", document.to_text())
    return json_path, csv_path
