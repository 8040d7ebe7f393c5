"""`uavplan run SCENARIO --out DIR`: plan, check, export and validate in one go."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import add_planner_options, plan_and_write, scenario_with_overrides
from mission_planner.cli.validate import (
    add_simulation_options,
    simulation_spec_from,
    validate_and_write,
)
from mission_planner.cli.verdict import not_flyable, verdict
from mission_planner.fileio import check_outputs
from mission_planner.mission.builder import PLAN_FILES
from mission_planner.study.report import REPORT_NAME, write_report


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run",
        help=help_of("run"),
        description="Plan SCENARIO, check and smooth the path, write plan.json, "
        "mission.plan and mission.waypoints, fly mission.plan in JSBSim and score it "
        "(validation.json, flight.csv), and write report.html, all in DIR. A plan that is "
        "not flyable (infeasible, or failing a check) gets no mission files and is not "
        "flown. Exit 0 when the plan is flyable and its flight passed; 1 otherwise; 2 for "
        "bad input.",
    )
    p.add_argument("scenario", help="scenario file (missions/*.yaml)")
    add_planner_options(p)
    add_simulation_options(p, seed_flag="--turbulence-seed")
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenario = scenario_with_overrides(args)
    spec = simulation_spec_from(args, scenario)  # bad options refused before planning
    # The wind it is flown in is the wind the take-off is planned for (path/wind.py).
    scenario = scenario.model_copy(update={"simulation": spec})
    from flightsim.airframes import airframe_for  # JSBSim only for this command
    from flightsim.report import VALIDATION_FILES
    from flightsim.runway import CrosswindRefused, refuse_crosswind

    # Every file the run writes, checked before it plans: a refusal writes nothing.
    check_outputs(args.out, (*PLAN_FILES, *VALIDATION_FILES, REPORT_NAME), field="--out")

    # A vehicle no airframe can fly is refused before planning, not after.
    ends = (scenario.start[2] * scenario.scale, scenario.goal[2] * scenario.scale)
    airframe = airframe_for(
        scenario, spec.aircraft, altitudes_m=ends, autopilot_bank_deg=spec.max_bank_deg
    )
    runway = scenario.mission.takeoff.heading_deg
    if scenario.mission.takeoff.enabled and runway is not None:  # so is a crosswind on it
        refuse_crosswind(scenario, spec, airframe, runway)
    result, document, _ = plan_and_write(args, scenario)
    out = Path(args.out)
    if not document.flyable:
        print(f"not flown: the plan is not flyable; wrote {write_report(out)}")
        outcome = verdict([not_flyable(document)])
    else:
        try:
            outcome = validate_and_write(out / "mission.plan", result.scenario, spec, document, out)
        except CrosswindRefused as exc:  # on the runway the planner chose: not flown
            print(f"not flown: {exc.problem}; wrote {write_report(out)}")
            outcome = verdict([f"not flown: {exc.problem}"])
        else:
            print(f"wrote {write_report(out)}")
    print(outcome.line)
    return outcome.code
