"""THE PAPER'S PUBLISHED NUMBERS, not ours: the figures ``encircle results`` puts beside a run's.

From seed-paper.txt (shared/docs/): Table I "Curriculum learning and test for a stationary target
encirclement", Table II "... for a moving target encirclement" and Table III "Generalization results. The
moving target speed is 0.4." Tables I and II give S% and UN per curriculum stage and a final 500-episode
test; the per-stage UN sum to the totals in shared/docs/paper.md (11,900 and 13,900). Table II has an empty
v_T = 0.0 row: its 13,900 updates start from v_T = 0.2, so a stationary stage gets no Table II figures.
Table III tests one policy, trained at n = 5, m = 2, v_T = 0.4, on n = 3 ... 7 and m = 2, 3, 4.

Example:
    >>> paper_stage("table2", 8, 0.6).updates, paper_cell("table3", 7, 4, 0.4), paper_cell("table3", 7, 4, 0.2)
    (12200, 80.0, None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PAPERS = ("table1", "table2", "table3")
"""The paper's tables by name: Table I (stationary curriculum), Table II (moving), Table III (generalization)."""
TITLES = {"table1": "Table I", "table2": "Table II", "table3": "Table III"}
PAPER_ENV_STEPS_PER_UPDATE = 4096
"""The paper samples 128 steps × 32 envs per PPO update (Sec. IV-B)."""
PAPER_TEST_EPISODES = 500
"""Episodes of the paper's final tests and of each Table III cell."""


@dataclass(frozen=True)
class PaperStage:
    """One curriculum stage as the paper reports it."""

    n_robots: int
    target_speed: float
    success_pct: float
    """S% at which the paper's stage ended (evaluations every 50 updates)."""
    updates: int
    """UN in the stage; 0 means the first evaluation of the stage already passed."""


@dataclass(frozen=True)
class PaperTest:
    """The paper's final 500-episode test after the curriculum."""

    n_robots: int
    n_obstacles: int
    target_speed: float
    success_pct: float
    mpr: float
    mel: float
    total_updates: int
    """UN over the whole curriculum (the sum of the stages' UN)."""


PAPER_STAGES: dict[str, tuple[PaperStage, ...]] = {
    "table1": tuple(
        PaperStage(n, 0.0, s, un)
        for n, s, un in [
            (2, 97, 400),
            (3, 96, 900),
            (4, 93, 150),
            (5, 93, 1750),
            (6, 91, 150),
            (7, 91, 950),
            (8, 92, 7600),
        ]
    ),
    "table2": tuple(
        PaperStage(n, v, s, un)
        for v, row in [
            (0.2, [(2, 100, 50), (3, 100, 50), (4, 99, 50), (5, 98, 0), (6, 93, 0), (7, 93, 50), (8, 97, 200)]),
            (0.4, [(2, 100, 50), (3, 96, 50), (4, 96, 50), (5, 94, 50), (6, 94, 100), (7, 91, 50), (8, 97, 600)]),
            (0.6, [(2, 99, 50), (3, 97, 100), (4, 95, 50), (5, 96, 50), (6, 93, 50), (7, 96, 50), (8, 100, 12200)]),
        ]
        for n, s, un in row
    ),
}
"""The paper's per-stage S% and UN: Table I (stationary, by n) and Table II (moving, by v_T and n), all at m = 2."""
PAPER_TESTS: dict[str, PaperTest] = {
    "table1": PaperTest(8, 2, 0.0, 95.4, -0.223, 16.88, 11_900),
    "table2": PaperTest(8, 2, 0.6, 99.4, -0.244, 27.28, 13_900),
}
"""The paper's final test rows: Table I (n = 8, stationary) and Table II (n = 8, v_T = 0.6)."""
PAPER_STAGE_OBSTACLES = 2
"""Every stage of Tables I and II has m = 2 obstacles."""
PAPER_TABLE_III: dict[tuple[int, int], float] = {
    (m, n): s
    for m, row in (
        (2, (89.0, 99.8, 99.8, 96.0, 83.8)),
        (3, (86.0, 98.8, 99.6, 95.2, 83.0)),
        (4, (84.2, 99.6, 99.8, 94.0, 80.0)),
    )
    for n, s in zip(range(3, 8), row, strict=True)
}
"""Table III's S% by (obstacles m, robots n), of the policy trained at n = 5, m = 2, v_T = 0.4."""
TABLE_III_SPEED = 0.4
"""Table III's target speed."""


def paper_stage(paper: str, n_robots: int, target_speed: float) -> PaperStage | None:
    """The paper's stage for team size n and target speed v_T in table ``paper``, or None if it has none
    (Table III has no stages)."""
    for p in PAPER_STAGES.get(paper, ()):
        if p.n_robots == n_robots and math.isclose(p.target_speed, target_speed, abs_tol=1e-6):
            return p
    return None


def paper_cell(paper: str, n_robots: int, n_obstacles: int, target_speed: float) -> float | None:
    """The paper's S% for the task (n, m, v_T) in table ``paper``, or None where the table has no figure.

    Tables I and II: the S% at which the stage of that n and v_T ended (m = 2 only); Table III: its cell.
    """
    if paper == "table3":
        if not math.isclose(target_speed, TABLE_III_SPEED, abs_tol=1e-6):
            return None
        return PAPER_TABLE_III.get((n_obstacles, n_robots))
    if n_obstacles != PAPER_STAGE_OBSTACLES:
        return None
    stage = paper_stage(paper, n_robots, target_speed)
    return None if stage is None else float(stage.success_pct)
