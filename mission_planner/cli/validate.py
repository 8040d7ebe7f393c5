"""`uavplan validate MISSION --scenario S --out DIR`: fly the mission file in JSBSim and
score it; exit 0 when it passed, 1 when it entered a threat, went below the minimum height
above terrain or did not complete, 2 for bad input.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mission_planner.mission.formats import read_mission
from mission_planner.mission.plan_file import PlanDocument, read_plan_json
from mission_planner.planning.scenario import Scenario, load_scenario
from mission_planner.planning.sections import SimulationSpec

KNOT = 0.514444


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "validate",
        help="fly a mission file in JSBSim and score the flown trajectory",
        description="Fly MISSION (.plan or .waypoints, as it will be uploaded) in JSBSim with "
        "L1 guidance and TECS, then score it against the smoothed planned path: cross-track "
        "and altitude error, threat exposure, height above terrain, waypoints reached. "
        "Writes DIR/validation.json and DIR/flight.csv. Wind and turbulence default to the "
        "scenario's simulation: section. Exit 0 passed, 1 failed, 2 bad input.",
    )
    parser.add_argument("mission", metavar="MISSION", help="a .plan or .waypoints file")
    parser.add_argument("--scenario", required=True, metavar="SCENARIO_YAML")
    parser.add_argument(
        "--plan",
        metavar="PLAN_JSON",
        help="plan.json whose path is the reference (default: plan.json beside MISSION if "
        "there is one, else the mission's waypoints smoothed to the turn radius)",
    )
    add_simulation_options(parser)
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.set_defaults(func=run)


def add_simulation_options(parser: argparse.ArgumentParser, *, seed_flag: str = "--seed") -> None:
    parser.add_argument("--wind-speed", type=float, metavar="M_S", help="steady wind, m/s")
    parser.add_argument(
        "--wind-kt", type=float, metavar="KNOTS", help="steady wind in knots (instead of m/s)"
    )
    parser.add_argument(
        "--wind-from", type=float, metavar="DEG", help="direction the wind blows from, degrees"
    )
    parser.add_argument("--turbulence", choices=["none", "light", "moderate", "severe"])
    parser.add_argument("--turbulence-model", choices=["milspec", "tustin"])
    parser.add_argument(seed_flag, dest="sim_seed", type=int, metavar="N", help="turbulence seed")


def simulation_spec_from(args: argparse.Namespace, scenario: Scenario) -> SimulationSpec:
    from flightsim.settings import simulation_spec

    wind = args.wind_speed if args.wind_kt is None else args.wind_kt * KNOT
    return simulation_spec(
        scenario,
        wind_speed_m_s=wind,
        wind_from_deg=args.wind_from,
        turbulence=args.turbulence,
        turbulence_model=args.turbulence_model,
        seed=args.sim_seed,
    )


def validate_and_write(
    mission_path: Path,
    scenario: Scenario,
    spec: SimulationSpec,
    plan: PlanDocument | None,
    out: Path,
) -> int:
    """Fly, score, write validation.json and flight.csv, print the result; the exit code."""
    # flightsim is imported here so the rest of the CLI does not load JSBSim.
    from flightsim.report import write_validation
    from flightsim.validate import summary, validate

    result = validate(read_mission(mission_path), scenario, spec, plan=plan)
    json_path, csv_path = write_validation(
        out,
        result.log,
        result.report,
        mission_file=str(mission_path),
        scenario_file=scenario.source,
        reference=result.reference_source,
    )
    print(summary(result))
    print(f"wrote {json_path} and {csv_path}")
    for failure in result.report.failures:
        print(f"FAILED: {failure}")
    return 0 if result.report.passed else 1


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    spec = simulation_spec_from(args, scenario)
    plan_path = Path(args.plan) if args.plan else Path(args.mission).with_name("plan.json")
    plan = read_plan_json(plan_path) if args.plan or plan_path.exists() else None
    return validate_and_write(Path(args.mission), scenario, spec, plan, Path(args.out))
