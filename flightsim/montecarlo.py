"""Monte-Carlo validation: a mission flown N times, each flight's wind, turbulence and
initial conditions drawn from the scenario's `simulation.monte_carlo` ranges; the spread of
its tracking errors and its failure rates, each with a one-sided upper confidence bound.

Every flight draws from its own child of `numpy.random.SeedSequence(seed)`, so flight i
is the same whatever the number of flights before it or of worker processes.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from flightsim.score import ValidationReport
from flightsim.settings import SimulationSpec
from flightsim.validate import validate
from mission_planner.errors import InputError
from mission_planner.mission.documents import (
    Distribution,
    FlightAltitudeError,
    FlightCrossTrack,
    FlightRecord,
    MonteCarloRecord,
    Percentiles,
    Rate,
    Rates,
)
from mission_planner.mission.model import Mission
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.study.execution import Executor, LocalProcesses
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import MonteCarloSpec

MAX_FLIGHTS = 10_000
TURBULENCE_SEEDS = 2**31  # SimulationSpec.seed < 2**31

METHOD = (
    "Each flight draws its wind speed and direction, turbulence level and seed, heading "
    "offset and speed offset independently and uniformly from `ranges`, from its own child "
    "of numpy.random.SeedSequence(seed).spawn(flights). A rate is k of the N flights; its "
    "upper_bound is the one-sided Clopper-Pearson (exact binomial) upper bound at "
    "`confidence`: were the per-flight probability above it, k or fewer such flights in N "
    "would happen with probability below 1 - confidence. It covers only the variations "
    "drawn here, flown in this simulation, not the simulation's own error."
)


@dataclass(frozen=True, kw_only=True)
class FlightDraw:
    """One Monte-Carlo flight's drawn conditions."""

    index: int
    wind_speed_m_s: float
    wind_from_deg: float
    turbulence: str
    turbulence_seed: int
    heading_offset_deg: float
    speed_offset_m_s: float

    def spec(self, nominal: SimulationSpec) -> SimulationSpec:
        """The nominal flight's settings with this flight's conditions."""
        changes = asdict(self)
        changes.pop("index")
        changes["seed"] = changes.pop("turbulence_seed")
        return SimulationSpec.model_validate({**nominal.model_dump(), **changes})


def draw_flights(spec: MonteCarloSpec, flights: int) -> tuple[FlightDraw, ...]:
    """`flights` draws from `spec`'s ranges, flight i from child i of its seed."""
    draws = []
    for i, child in enumerate(np.random.SeedSequence(spec.seed).spawn(flights)):
        rng = np.random.default_rng(child)
        # Always the same draws in the same order, so a flight's values do not depend on
        # which ranges are degenerate.
        wind, wind_from, level, heading, speed = rng.uniform(size=5)
        draws.append(
            FlightDraw(
                index=i,
                wind_speed_m_s=_within(spec.wind_speed_m_s, wind),
                wind_from_deg=_within(spec.wind_from_deg, wind_from) % 360.0,
                turbulence=spec.turbulence[int(level * len(spec.turbulence))],
                turbulence_seed=int(rng.integers(TURBULENCE_SEEDS)),
                heading_offset_deg=_within(spec.heading_offset_deg, heading),
                speed_offset_m_s=_within(spec.speed_offset_m_s, speed),
            )
        )
    return tuple(draws)


def _within(bounds: tuple[float, float], u: float) -> float:
    lo, hi = bounds
    return float(lo + (hi - lo) * u)


@dataclass(frozen=True, kw_only=True)
class FlightOutcome:
    """What one Monte-Carlo flight did; the metrics are None when it raised (`error`)."""

    draw: FlightDraw
    failures: tuple[str, ...]
    error: str | None = None
    cross_track_mean_m: float | None = None
    cross_track_p95_m: float | None = None
    cross_track_max_m: float | None = None
    altitude_error_mean_m: float | None = None
    altitude_error_max_m: float | None = None
    seconds_inside_threats: float | None = None
    max_penetration_m: float | None = None
    min_agl_m: float | None = None
    crashed: bool = False
    entered_threat: bool = False
    entered_zone: bool = False  # a no-fly zone, or out of an inclusion zone
    breached_fence: bool = False
    completed: bool = False
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    @property
    def passed(self) -> bool:
        return not self.failures

    @classmethod
    def of(cls, draw: FlightDraw, report: ValidationReport, *, fenced: bool) -> FlightOutcome:
        entered = report.seconds_inside_threats > 0
        # The exporter's fence circles are the threat circles themselves (builder._fence):
        # a flight breached the fence when it entered a threat of a fenced mission.
        breaches = getattr(report, "fence_breaches", None)
        return cls(
            draw=draw,
            failures=tuple(report.failures),
            cross_track_mean_m=report.cross_track.mean,
            cross_track_p95_m=report.cross_track.p95,
            cross_track_max_m=report.cross_track.max,
            altitude_error_mean_m=report.altitude_error_mean_m,
            altitude_error_max_m=report.altitude_error_max_m,
            seconds_inside_threats=report.seconds_inside_threats,
            max_penetration_m=report.max_penetration_m,
            min_agl_m=report.min_agl_m,
            crashed=report.crash is not None,
            entered_threat=entered,
            entered_zone=report.seconds_inside_zones > 0,
            breached_fence=bool(breaches) if breaches is not None else fenced and entered,
            completed=report.completed,
            sim_time_s=report.sim_time_s,
            wall_time_s=report.wall_time_s,
        )

    def record(self) -> FlightRecord:
        """validation.json's record of this flight (`monte_carlo.per_flight`)."""
        return FlightRecord(
            **asdict(self.draw),
            passed=self.passed,
            failures=self.failures,
            error=self.error,
            cross_track_error_m=FlightCrossTrack(
                mean=self.cross_track_mean_m, p95=self.cross_track_p95_m, max=self.cross_track_max_m
            ),
            altitude_error_m=FlightAltitudeError(
                mean=self.altitude_error_mean_m, max=self.altitude_error_max_m
            ),
            seconds_inside_threats=self.seconds_inside_threats,
            max_penetration_m=self.max_penetration_m,
            min_agl_m=self.min_agl_m,
            crashed=self.crashed,
            entered_threat=self.entered_threat,
            entered_zone=self.entered_zone,
            breached_fence=self.breached_fence,
            completed=self.completed,
            sim_time_s=self.sim_time_s,
            wall_time_s=self.wall_time_s,
        )


# -- flying ------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Flights:
    """What every flight of one Monte-Carlo run shares, sent once to each worker."""

    mission: Mission
    scenario: Scenario
    nominal: SimulationSpec
    plan: PlanDocument | None


def _setup(flights: _Flights) -> _Flights:
    return flights


def _fly_one(w: _Flights, draw: FlightDraw) -> FlightOutcome:
    started = time.perf_counter()
    try:
        result = validate(
            w.mission, w.scenario, draw.spec(w.nominal), plan=w.plan, refuse_crosswind=False
        )
    except Exception as exc:  # one flight's failure must not lose the others
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f" ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
        return FlightOutcome(
            draw=draw,
            failures=(f"flight {draw.index} raised {type(exc).__name__}: {exc}",),
            error=f"{type(exc).__name__}: {exc}{where}",
            wall_time_s=time.perf_counter() - started,
        )
    return FlightOutcome.of(draw, result.report, fenced=bool(w.mission.fence_circles))


@dataclass(frozen=True, kw_only=True)
class MonteCarloResult:
    spec: MonteCarloSpec
    outcomes: tuple[FlightOutcome, ...]
    fenced: bool  # the mission has geofence circles
    workers: int
    wall_time_s: float

    @property
    def failed(self) -> int:
        return sum(1 for o in self.outcomes if not o.passed)


def run_monte_carlo(
    mission: Mission,
    scenario: Scenario,
    nominal: SimulationSpec,
    flights: int,
    *,
    plan: PlanDocument | None = None,
    workers: int = 1,
    progress: Callable[[FlightOutcome], None] | None = None,
    executor: Executor | None = None,
) -> MonteCarloResult:
    """Fly `mission` `flights` times with conditions drawn from `nominal.monte_carlo`,
    on `executor` (default: `workers` local processes); the outcomes in flight order."""
    if not 1 <= flights <= MAX_FLIGHTS:
        raise InputError(f"expected 1 to {MAX_FLIGHTS}, got {flights}", field="flights")
    started = time.perf_counter()
    draws = draw_flights(nominal.monte_carlo, flights)
    where = executor or LocalProcesses(max(1, min(workers, flights)))
    outcomes = where.map(
        _fly_one,
        [(d,) for d in draws],
        setup=_setup,
        setup_args=(_Flights(mission=mission, scenario=scenario, nominal=nominal, plan=plan),),
        progress=progress,
        describe=lambda t: f"Monte-Carlo flight {t[0].index} on {scenario.name}",
    )
    return MonteCarloResult(
        spec=nominal.monte_carlo,
        outcomes=tuple(outcomes),
        fenced=bool(mission.fence_circles),
        workers=where.workers,
        wall_time_s=time.perf_counter() - started,
    )


# -- the summary -------------------------------------------------------------------------


def clopper_pearson_upper(k: int, n: int, confidence: float) -> float:
    """One-sided exact binomial upper confidence bound on a probability, k events in n."""
    from scipy.stats import beta

    if not 0 <= k <= n or n < 1:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    return 1.0 if k == n else float(beta.ppf(confidence, k + 1, n - k))


def rate(k: int, n: int, confidence: float) -> Rate:
    return Rate(count=k, fraction=k / n, upper_bound=clopper_pearson_upper(k, n, confidence))


def percentiles(values: Sequence[float | None]) -> Percentiles:
    """p50, p95 and max of the values present (None for a flight that raised)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return Percentiles(p50=None, p95=None, max=None)
    return Percentiles(
        p50=float(np.percentile(v, 50)), p95=float(np.percentile(v, 95)), max=float(v.max())
    )


def monte_carlo_record(result: MonteCarloResult) -> MonteCarloRecord:
    """validation.json's `monte_carlo` block."""
    spec, out = result.spec, result.outcomes
    n, c = len(out), spec.confidence
    return MonteCarloRecord(
        flights=n,
        seed=spec.seed,
        confidence=c,
        ranges=spec,
        method=METHOD,
        passed=result.failed == 0,
        distribution=Distribution(
            cross_track_p95_m=percentiles([o.cross_track_p95_m for o in out]),
            cross_track_max_m=percentiles([o.cross_track_max_m for o in out]),
            altitude_error_mean_m=percentiles([o.altitude_error_mean_m for o in out]),
            altitude_error_max_m=percentiles([o.altitude_error_max_m for o in out]),
        ),
        rates=Rates(
            entered_threat=rate(sum(o.entered_threat for o in out), n, c),
            entered_zone=rate(sum(o.entered_zone for o in out), n, c),
            # None: the mission has no geofence to breach (a .waypoints file).
            breached_fence=rate(sum(o.breached_fence for o in out), n, c)
            if result.fenced
            else None,
            crashed=rate(sum(o.crashed for o in out), n, c),
            raised=rate(sum(o.error is not None for o in out), n, c),
            failed=rate(result.failed, n, c),
        ),
        per_flight=tuple(o.record() for o in out),
        workers=result.workers,
        wall_time_s=result.wall_time_s,
    )


def summary(result: MonteCarloResult) -> str:
    """One line for people: the failure rate and its bound, the spread of the errors."""
    block = monte_carlo_record(result)
    failed = block.rates.failed
    xte = block.distribution.cross_track_max_m
    threat = block.rates.entered_threat
    spread = (
        f"cross-track max over flights p50 {xte.p50:.1f} m, p95 {xte.p95:.1f} m, "
        f"max {xte.max:.1f} m; "
        if xte.max is not None
        else ""
    )
    return (
        f"Monte-Carlo: {failed.count} of {block.flights} flights failed "
        f"(upper {block.confidence:.0%} bound {_pct(failed.upper_bound)}); "
        f"{threat.count} entered a threat (bound {_pct(threat.upper_bound)}); "
        f"{spread}{result.wall_time_s:.1f} s on {result.workers} worker(s)"
    )


def _pct(p: float) -> str:
    return f"{100 * p:.1f}%"
