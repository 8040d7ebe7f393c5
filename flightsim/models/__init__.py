"""The UAV airframes written in this repository, as JSBSim models (aircraft/<name>/), and
the design sheet they are written from (`design`)."""

from pathlib import Path

AIRCRAFT_DIR = Path(__file__).parent / "aircraft"
