"""The default planner's optimizer: L-SHADE with the paper's chaotic mechanisms, started
from routes.

`SeededChaoticLSHADE` is L-SHADE (`lshade.py`: adapted F and CR, current-to-pbest/1 with
an archive, linear population reduction) whose generations end with chaotic DE's three
mechanisms (`chaotic.py`: logistic-map search around the best, chaotic moves of the
losers, a disturbance of the best on premature convergence), and whose initial
population holds, besides random points, the given seeds (the grid routes of
`planning/routes.py`) and noisy copies of them. The seeds put the search in the right
corridors from the first generation and the adaptive DE refines them; the chaotic
mechanisms are there to switch on, off by default (`DEFAULT_CHAOTIC`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mission_planner.planning.optimize.chaotic import ChaoticDE
from mission_planner.planning.optimize.de import Array, Objective
from mission_planner.planning.optimize.lshade import LSHADE
from mission_planner.world.scenario import ChaoticSpec

# The default planner's chaotic settings: all three mechanisms off. Tuned at an equal
# budget on eight generated scenarios (threat fields, valleys, a ring; never the bundled
# ones; docs/planner.md): with the routes as seeds no mechanism helped consistently (each
# within a few tenths of a percent either way, the disturbance worse on most), so every
# evaluation is left to L-SHADE itself. They stay available, switched on here.
DEFAULT_CHAOTIC = ChaoticSpec(search=False, mutate_losers=False, disturbance=False)
SEED_SHARE = 0.5  # of the initial population: the seeds and noisy copies of them
SEED_NOISE = 0.01  # standard deviation of the copies' noise, in genes


class SeededChaoticLSHADE(LSHADE, ChaoticDE):
    """L-SHADE + chaotic search, loser mutation and disturbance, seeded with `seeds`."""

    name = "lcde"

    def __init__(
        self,
        problem: Objective,
        *,
        seeds: Array | None = None,
        seed_share: float = SEED_SHARE,
        seed_noise: float = SEED_NOISE,
        chaotic: ChaoticSpec | None = None,
        **kwargs: Any,
    ) -> None:
        self.seeds = np.empty((0, problem.dimension)) if seeds is None else np.asarray(seeds)
        self.seed_share = seed_share
        self.seed_noise = seed_noise
        super().__init__(problem, chaotic=chaotic or DEFAULT_CHAOTIC, **kwargs)

    def setup(self) -> None:
        super().setup()  # random population, then the logistic maps
        k = len(self.seeds)
        if k == 0:
            return
        m = min(self.size, max(k, round(self.seed_share * self.size)))
        copies = self.seeds[np.arange(m) % k]
        noise = self.rng.normal(0.0, self.seed_noise, copies.shape)
        noise[: min(k, m)] = 0.0  # every seed once as it is
        self.population[:m] = np.clip(copies + noise, 0.0, 1.0)
