"""Real-time factor of validating the planned paper mission (target >= 300x here).

Prints the flight's real-time factor beside raw JSBSim's (the same model stepped with no
guidance, measured in the same run), so the ratio shows what our Python costs per step.
Run: .venv/bin/python bench/flight.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time

from flightsim.aircraft import JSBSimAircraft
from flightsim.settings import SimulationSpec
from flightsim.validate import validate
from mission_planner.mission.builder import build_mission
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.path.flyable import smooth_path
from mission_planner.planning.planner import plan
from mission_planner.world.scenario_file import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario("missions/paper.yaml")
    # The paper mission as `uavplan run` makes it: planned, smoothed, exported.
    result = plan(scenario)
    document = PlanDocument.of(result, smooth_path(result.waypoints_enu_m, scenario))
    mission = build_mission(document)
    spec = SimulationSpec.model_validate({})

    raw = []
    for _ in range(args.repeat):
        aircraft = JSBSimAircraft(fdm_rate_hz=spec.fdm_rate_hz)
        aircraft.start(latitude_deg=47.4, longitude_deg=8.5, altitude_m=1500, course_deg=30,
                       airspeed_m_s=45)  # fmt: skip
        steps = int(150 * spec.fdm_rate_hz)
        started = time.perf_counter()
        aircraft.run(steps)
        raw.append(steps * aircraft.dt_s / (time.perf_counter() - started))

    flown, validated = [], []
    for _ in range(args.repeat):
        started = time.perf_counter()
        v = validate(mission, scenario, spec, plan=document)
        log = v.log
        flown.append(log.realtime_factor)
        validated.append(log.sim_time_s / (time.perf_counter() - started))
        assert v.report.completed
    raw_rtf, fly_rtf, all_rtf = (statistics.median(v) for v in (raw, flown, validated))
    print(f"paper mission: {log.sim_time_s:.0f} s flown, FDM {spec.fdm_rate_hz:g} Hz, "
          f"control {spec.control_rate_hz:g} Hz (median of {args.repeat})")  # fmt: skip
    print(f"raw JSBSim (no autopilot)        {raw_rtf:8.0f}x real time")
    print(f"flight (fly)                     {fly_rtf:8.0f}x  ({fly_rtf / raw_rtf:.2f} of raw)")
    print(f"validation (fly + score)         {all_rtf:8.0f}x  target >= 300x: "
          f"{'met' if all_rtf >= 300 else 'NOT met'}")  # fmt: skip


if __name__ == "__main__":
    main()
