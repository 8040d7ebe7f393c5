"""Real-time factor of validating the planned paper mission, beside raw JSBSim's.

Raw JSBSim is the same model stepped with no guidance; each repeat measures it and then
the flight, one after the other, so a load that comes and goes on a shared machine hits
both. Printed: raw JSBSim's real-time factor (the baseline), the flight's (fly) and the
validation's (fly + score, as `uavplan validate` runs it), each with its ratio to the raw
factor of its own repeat; the median over --repeat. Targets (#28): the validation at
>= 0.7 of raw JSBSim in the same run, and >= 300x real time.
The mission is the paper scenario's as `uavplan run` makes it: planned, smoothed, its
take-off and ending planned and checked (plan.json's document), exported.
Run: .venv/bin/python bench/flight.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time

from flightsim.aircraft import JSBSimAircraft
from flightsim.settings import SimulationSpec
from flightsim.validate import validate
from mission_planner.cli.plan import checked_document
from mission_planner.mission.builder import build_mission
from mission_planner.planning.planner import plan
from mission_planner.world.scenario_file import load_scenario

TARGET_OF_RAW = 0.7
TARGET_RTF = 300.0


def raw_factor(spec: SimulationSpec, model: str, seconds: float) -> float:
    """Real-time factor of `seconds` of JSBSim alone, trimmed in cruise, no autopilot."""
    aircraft = JSBSimAircraft(model=model, fdm_rate_hz=spec.fdm_rate_hz)
    aircraft.start(latitude_deg=47.4, longitude_deg=8.5, altitude_m=1500, course_deg=30,
                   airspeed_m_s=45)  # fmt: skip
    steps = int(seconds * spec.fdm_rate_hz)
    started = time.perf_counter()
    aircraft.run(steps)
    return steps * aircraft.dt_s / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    scenario = load_scenario("missions/paper.yaml")
    document, *_ = checked_document(plan(scenario))
    mission = build_mission(document)
    spec = SimulationSpec.model_validate({})
    v = validate(mission, scenario, spec, plan=document)  # warm: imports, airframe probes
    model = v.log.aircraft

    raw, flown, validated = [], [], []
    for _ in range(args.repeat):
        raw.append(raw_factor(spec, model, v.log.sim_time_s))
        started = time.perf_counter()
        v = validate(mission, scenario, spec, plan=document)
        validated.append(v.log.sim_time_s / (time.perf_counter() - started))
        flown.append(v.log.realtime_factor)
        assert v.report.completed
    med = statistics.median
    raw_rtf, fly_rtf, all_rtf = med(raw), med(flown), med(validated)
    fly_ratio = med(f / r for f, r in zip(flown, raw, strict=True))
    all_ratio = med(a / r for a, r in zip(validated, raw, strict=True))
    print(f"paper mission: {v.log.sim_time_s:.0f} s flown on the {model}, FDM "
          f"{spec.fdm_rate_hz:g} Hz, control {spec.control_rate_hz:g} Hz "
          f"(median of {args.repeat}, each beside its own raw run)")  # fmt: skip
    print(f"raw JSBSim (no autopilot), baseline {raw_rtf:8.0f}x real time")
    print(f"flight (fly)                     {fly_rtf:8.0f}x  {fly_ratio:.2f} of raw")
    print(f"validation (fly + score)         {all_rtf:8.0f}x  {all_ratio:.2f} of raw")
    met = all_ratio >= TARGET_OF_RAW
    print(f"target: validation >= {TARGET_OF_RAW:g} of raw JSBSim in the same run: "
          f"{'met' if met else 'NOT met'} ({all_ratio:.2f})")  # fmt: skip
    print(f"target: validation >= {TARGET_RTF:.0f}x real time: "
          f"{'met' if all_rtf >= TARGET_RTF else 'NOT met'} ({all_rtf:.0f}x)")  # fmt: skip


if __name__ == "__main__":
    main()
