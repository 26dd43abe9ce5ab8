"""The paper's study: capacity and outage against the mission duration T, over random layouts.

For every MBS count and every layout, one :class:`~uav_cell_planner.core.Planner`
serves all durations and objectives (its reward tables are cached), which is what
makes the sweep cheap. Layout ``j`` (0-based) of the ``M``-MBS family is
``random_layout(seed=seed_offset + 1000 * M + j, n_mbs=M, n_ues=n_ues)``, so a
study is reproducible and two runs with different ``--networks`` share their
first layouts.

Methods (the columns of the results):

- ``pf``, ``sum_rate``, ``p5``: the raw DP path of that objective, flown as
  straight legs, evaluated at ``t_i = i * delta`` (the waypoints);
- ``pf_bezier``: the PF path smoothed by the global Bezier curve, evaluated at
  the same times (doc/model.md, "Evaluation of a trajectory").
"""
from __future__ import annotations

import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core import DEFAULT_MISSION, Mission, Planner, ScenarioError, minimum_steps, random_layout
from ..core.constants import TOLERANCE

#: Method name -> (objective, smoothing) of the plan that is evaluated.
METHODS: dict[str, tuple[str, str]] = {
    "pf": ("pf", "none"),
    "sum_rate": ("sum_rate", "none"),
    "p5": ("p5", "none"),
    "pf_bezier": ("pf", "bezier"),
}

#: Readable labels of the methods, for tables and plots.
METHOD_LABELS: dict[str, str] = {"pf": "PF", "sum_rate": "sum-rate", "p5": "5pSE", "pf_bezier": "PF + Bezier"}

#: Seed stride between MBS-count families: layout j of the M-MBS family has seed offset + 1000 M + j.
SEED_STRIDE = 1000


@dataclass(frozen=True)
class SweepConfig:
    """What the study sweeps.

    :param mbs_counts: MBS counts, one family of layouts each.
    :param n_ues: UEs per layout.
    :param networks: random layouts per MBS count.
    :param t_max_s: largest mission duration T, s (included if on the step).
    :param t_step_s: step of T, s; a multiple of ``mission.delta`` (None: ``delta``).
    :param mission: the mission whose duration is swept (grid, radio, start, goal, delta, v_max).
    :param seed_offset: added to every layout seed.
    """

    mbs_counts: tuple[int, ...] = (4, 5, 6)
    n_ues: int = 100
    networks: int = 20
    t_max_s: float = 320.0
    t_step_s: float | None = None
    mission: Mission = field(default=DEFAULT_MISSION)
    seed_offset: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mbs_counts", tuple(int(m) for m in self.mbs_counts))
        if not self.mbs_counts or min(self.mbs_counts) < 1:
            raise ScenarioError(f"MBS counts must be >= 1, got {list(self.mbs_counts)}")
        if self.n_ues < 1:
            raise ScenarioError(f"UEs per layout must be >= 1, got {self.n_ues}")
        if self.networks < 1:
            raise ScenarioError(f"networks (layouts per MBS count) must be >= 1, got {self.networks}")
        delta = self.mission.delta
        step = self.step_s
        ratio = step / delta
        if not (step > 0 and math.isfinite(step)) or abs(ratio - round(ratio)) > TOLERANCE or round(ratio) < 1:
            raise ScenarioError(f"T step must be a positive multiple of delta {delta:g} s, got {step:g} s")
        if self.t_max_s < self.t_min_s - TOLERANCE:
            raise ScenarioError(
                f"largest duration {self.t_max_s:g} s is below the minimum feasible duration {self.t_min_s:g} s"
            )

    @property
    def step_s(self) -> float:
        """Step of T, s."""
        return float(self.mission.delta if self.t_step_s is None else self.t_step_s)

    @property
    def t_min_s(self) -> float:
        """The minimum feasible duration, s: ``minimum_steps(mission) * delta`` (at least one step)."""
        steps = minimum_steps(self.mission)
        if steps is None:
            raise ScenarioError("the goal is not reachable from the start with any action within v_max")
        return max(1, steps) * self.mission.delta

    def durations(self) -> np.ndarray:
        """(n_T,) swept durations T, s: ``t_min, t_min + step, ...`` up to ``t_max``."""
        count = int(math.floor((self.t_max_s - self.t_min_s) / self.step_s + TOLERANCE)) + 1
        return self.t_min_s + np.arange(count) * self.step_s

    def seed(self, n_mbs: int, network: int) -> int:
        """Seed of layout ``network`` (0-based) of the ``n_mbs`` family."""
        return self.seed_offset + SEED_STRIDE * n_mbs + network


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Per-layout figures of a sweep.

    :param config: the sweep that produced them.
    :param durations_s: (n_T,) swept T, s.
    :param methods: method names, the last axis.
    :param capacity: (n_mbs_counts, networks, n_T, n_methods) mean per-UE capacity, bps/Hz.
    :param outage: same shape, outage probability in [0, 1].
    """

    config: SweepConfig
    durations_s: np.ndarray
    methods: tuple[str, ...]
    capacity: np.ndarray
    outage: np.ndarray

    def mean(self, metric: str) -> np.ndarray:
        """(n_mbs_counts, n_T, n_methods) ``metric`` ('capacity' or 'outage') averaged over the layouts."""
        return getattr(self, metric).mean(axis=1)

    def std(self, metric: str) -> np.ndarray:
        """Same shape as :meth:`mean`: the standard deviation over the layouts (ddof=0)."""
        return getattr(self, metric).std(axis=1)


def sweep_layout(config: SweepConfig, n_mbs: int, network: int) -> tuple[np.ndarray, np.ndarray]:
    """(n_T, n_methods) capacity and outage of one layout for every duration and method."""
    mission = config.mission
    layout = random_layout(config.seed(n_mbs, network), n_mbs, config.n_ues, mission.area)
    planner = Planner(mission, layout)
    planner.precompute({objective for objective, _ in METHODS.values()})
    durations = config.durations()
    capacity = np.empty((durations.size, len(METHODS)))
    outage = np.empty_like(capacity)
    for t, duration in enumerate(durations):
        timed = mission.replace(duration=float(duration))
        for m, (objective, smoothing) in enumerate(METHODS.values()):
            plan = planner.plan(objective, smoothing=smoothing, mission=timed)
            flown = plan.trajectory() if smoothing == "bezier" else plan.waypoint_trajectory()
            evaluation = planner.evaluate(flown)
            capacity[t, m], outage[t, m] = evaluation.capacity, evaluation.outage
    return capacity, outage


def _sweep_task(task: tuple[SweepConfig, int, int]) -> tuple[int, int, np.ndarray, np.ndarray]:
    config, n_mbs, network = task
    capacity, outage = sweep_layout(config, n_mbs, network)
    return n_mbs, network, capacity, outage


def stderr_progress(message: str) -> None:
    """Default progress sink: one line on stderr."""
    print(message, file=sys.stderr, flush=True)


def run_sweep(
    config: SweepConfig,
    workers: int | None = None,
    progress: Callable[[str], None] | None = stderr_progress,
) -> SweepResult:
    """Run the study, in parallel over layouts.

    :param workers: worker processes (None: ``os.cpu_count()``); 1 runs in this process.
    :param progress: called with one line per finished layout (None: silent).
    """
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise ScenarioError(f"workers must be >= 1, got {workers}")
    durations = config.durations()
    shape = (len(config.mbs_counts), config.networks, durations.size, len(METHODS))
    capacity, outage = np.full(shape, np.nan), np.full(shape, np.nan)
    tasks = [(config, n_mbs, j) for n_mbs in config.mbs_counts for j in range(config.networks)]
    row = {n_mbs: i for i, n_mbs in enumerate(config.mbs_counts)}

    def store(done: int, result: tuple[int, int, np.ndarray, np.ndarray]) -> None:
        n_mbs, network, cap, out = result
        capacity[row[n_mbs], network], outage[row[n_mbs], network] = cap, out
        if progress is not None:
            progress(f"layout {done}/{len(tasks)} done ({n_mbs} MBSs, seed {config.seed(n_mbs, network)})")

    if workers == 1:
        for done, task in enumerate(tasks, 1):
            store(done, _sweep_task(task))
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            futures = [pool.submit(_sweep_task, task) for task in tasks]
            for done, future in enumerate(as_completed(futures), 1):
                store(done, future.result())
    return SweepResult(config, durations, tuple(METHODS), capacity, outage)
