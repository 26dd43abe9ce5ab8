"""The paper's study: capacity and outage against the mission duration T, over random layouts.

For every MBS count and every layout, one :class:`~uav_cell_planner.core.Planner`
serves all durations and methods (its reward tables are computed once, by
``precompute``), which is what makes the sweep cheap; one such layout is one task
of the engine (:mod:`.engine`: a local process pool, or Dask).

Layouts (``design``):

- ``paired`` (default): layout ``j`` of every MBS count comes from the one seed
  ``seed_offset + 1000 * base_mbs + j`` (4000 + j by default) through
  :func:`~uav_cell_planner.core.layout.nested_layout`: the same UEs and the same
  first MBSs for every MBS count, the 5th and 6th MBS added to the 4-MBS network.
  The 4-MBS layouts are bit-identical to ``random_layout(4000 + j, 4, n_ues)``, the
  layouts of the earlier (independent) design, so its 4-MBS figures are unchanged.
- ``independent``: the earlier design, layout ``j`` of the ``M``-MBS family is
  ``random_layout(seed_offset + 1000 * M + j, M, n_ues)``.

Either way a run with more ``networks`` extends a run with fewer.

Methods (the columns of the results):

- ``pf``, ``sum_rate``, ``p5``: the raw DP path of that objective, flown as
  straight legs, evaluated at ``t_i = i * delta`` (the waypoints);
- ``pf_bezier``: the PF path smoothed by the global Bezier curve, evaluated at
  the same times (doc/model.md, "Evaluation of a trajectory").
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..core import DEFAULT_MISSION, Layout, Mission, Planner, ScenarioError, minimum_steps, random_layout
from ..core.constants import TOLERANCE
from ..core.layout import nested_layout
from .engine import PoolEngine
from .progress import Progress
from .stats import mean_ci

if TYPE_CHECKING:
    from .engine import Engine
    from .store import ResultStore

#: Method name -> (objective, smoothing) of the plan that is evaluated.
METHODS: dict[str, tuple[str, str]] = {
    "pf": ("pf", "none"),
    "sum_rate": ("sum_rate", "none"),
    "p5": ("p5", "none"),
    "pf_bezier": ("pf", "bezier"),
}

#: Readable labels of the methods, for tables and plots.
METHOD_LABELS: dict[str, str] = {"pf": "PF", "sum_rate": "sum-rate", "p5": "5pSE", "pf_bezier": "PF + Bezier"}

#: Seed stride between MBS-count families: layout j of the M-MBS family has seed offset + 1000 M + j
#: (independent design), or offset + 1000 base_mbs + j for every M (paired design).
SEED_STRIDE = 1000

#: Layout designs: ``paired`` (nested MBS sets, shared UEs) or ``independent`` (one draw per MBS count).
DESIGNS = ("paired", "independent")

#: MBS count of the paired design's base network: its layouts are the independent design's ones.
PAIRED_BASE_MBS = 4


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
    :param t_start_s: smallest swept T, s, a multiple of delta (None: the minimum feasible duration).
    :param methods: the evaluated methods, a subset of :data:`METHODS` in any order.
    :param design: ``paired`` or ``independent`` layouts (module docstring).
    :param base_mbs: MBS count of the paired design's base network.
    """

    mbs_counts: tuple[int, ...] = (4, 5, 6)
    n_ues: int = 100
    networks: int = 20
    t_max_s: float = 320.0
    t_step_s: float | None = None
    mission: Mission = field(default=DEFAULT_MISSION)
    seed_offset: int = 0
    t_start_s: float | None = None
    methods: tuple[str, ...] = tuple(METHODS)
    design: str = "paired"
    base_mbs: int = PAIRED_BASE_MBS

    def __post_init__(self) -> None:
        object.__setattr__(self, "mbs_counts", tuple(int(m) for m in self.mbs_counts))
        object.__setattr__(self, "methods", tuple(self.methods))
        if not self.mbs_counts or min(self.mbs_counts) < 1:
            raise ScenarioError(f"MBS counts must be >= 1, got {list(self.mbs_counts)}")
        if len(set(self.mbs_counts)) != len(self.mbs_counts):
            raise ScenarioError(f"MBS counts must be distinct, got {list(self.mbs_counts)}")
        if self.n_ues < 1:
            raise ScenarioError(f"UEs per layout must be >= 1, got {self.n_ues}")
        if self.networks < 1:
            raise ScenarioError(f"networks (layouts per MBS count) must be >= 1, got {self.networks}")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods or len(set(self.methods)) != len(self.methods):
            raise ScenarioError(
                f"methods must be distinct names among {', '.join(METHODS)}, got {list(self.methods)}"
            )
        if self.design not in DESIGNS:
            raise ScenarioError(f"design must be one of {', '.join(DESIGNS)}, got {self.design!r}")
        if self.base_mbs < 1:
            raise ScenarioError(f"base_mbs must be >= 1, got {self.base_mbs}")
        delta = self.mission.delta
        for name, value in (("T step", self.step_s), ("smallest T", self.t_start_s)):
            if value is None:
                continue
            ratio = value / delta
            if not (value > 0 and math.isfinite(value)) or abs(ratio - round(ratio)) > TOLERANCE or round(ratio) < 1:
                raise ScenarioError(f"{name} must be a positive multiple of delta {delta:g} s, got {value:g} s")
        if self.t_start_s is not None and self.t_start_s < self.t_min_s - TOLERANCE:
            raise ScenarioError(
                f"smallest T {self.t_start_s:g} s is below the minimum feasible duration {self.t_min_s:g} s"
            )
        if self.t_max_s < self.first_t_s - TOLERANCE:
            raise ScenarioError(
                f"largest duration {self.t_max_s:g} s is below the "
                + ("minimum feasible duration" if self.t_start_s is None else "smallest T")
                + f" {self.first_t_s:g} s"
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

    @property
    def first_t_s(self) -> float:
        """The smallest swept T, s (``t_start_s`` or the minimum feasible duration)."""
        return float(self.t_min_s if self.t_start_s is None else self.t_start_s)

    def durations(self) -> np.ndarray:
        """(n_T,) swept durations T, s: ``first, first + step, ...`` up to ``t_max``."""
        first = self.first_t_s
        count = int(math.floor((self.t_max_s - first) / self.step_s + TOLERANCE)) + 1
        return first + np.arange(count) * self.step_s

    def seed(self, n_mbs: int, network: int) -> int:
        """Seed of layout ``network`` (0-based) of the ``n_mbs`` family."""
        family = self.base_mbs if self.design == "paired" else n_mbs
        return self.seed_offset + SEED_STRIDE * family + network

    def layout(self, n_mbs: int, network: int) -> Layout:
        """Layout ``network`` (0-based) of the ``n_mbs`` family, as the design draws it."""
        seed, area = self.seed(n_mbs, network), self.mission.area
        if self.design == "paired":
            return nested_layout(seed, n_mbs, self.n_ues, area, self.base_mbs)
        return random_layout(seed, n_mbs, self.n_ues, area)

    @property
    def layouts(self) -> int:
        """Layouts of the sweep, all MBS counts together."""
        return len(self.mbs_counts) * self.networks

    def key(self) -> dict[str, Any]:
        """What fixes every layout's figures (all but ``networks``): results with equal keys can be mixed."""
        mission = self.mission.to_dict()
        mission.pop("duration")  # swept
        return {
            "mbs_counts": list(self.mbs_counts),
            "n_ues": self.n_ues,
            "durations_s": [float(t) for t in self.durations()],
            "methods": list(self.methods),
            "design": self.design,
            "base_mbs": self.base_mbs if self.design == "paired" else None,
            "seed_offset": self.seed_offset,
            "mission": mission,
        }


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

    def ci95(self, metric: str) -> np.ndarray:
        """Same shape as :meth:`mean`: half-width of the mean's 95 % t interval (NaN with one layout)."""
        return mean_ci(getattr(self, metric), axis=1)[1]


def sweep_layout(config: SweepConfig, n_mbs: int, network: int) -> tuple[np.ndarray, np.ndarray]:
    """(n_T, n_methods) capacity and outage of one layout for every duration and method.

    The reward tables of the layout are computed once (``precompute``) and serve every T and method.
    """
    mission = config.mission
    planner = Planner(mission, config.layout(n_mbs, network))
    chosen = [METHODS[m] for m in config.methods]
    planner.precompute({objective for objective, _ in chosen})
    durations = config.durations()
    capacity = np.empty((durations.size, len(chosen)))
    outage = np.empty_like(capacity)
    for t, duration in enumerate(durations):
        timed = mission.replace(duration=float(duration))
        for m, (objective, smoothing) in enumerate(chosen):
            plan = planner.plan(objective, smoothing=smoothing, mission=timed)
            flown = plan.trajectory() if smoothing == "bezier" else plan.waypoint_trajectory()
            evaluation = planner.evaluate(flown)
            capacity[t, m], outage[t, m] = evaluation.capacity, evaluation.outage
    return capacity, outage


def sweep_task(task: tuple[SweepConfig, int, int]) -> tuple[int, int, np.ndarray, np.ndarray]:
    """One engine task: ``(config, n_mbs, network)`` -> ``(n_mbs, network, capacity, outage)``."""
    config, n_mbs, network = task
    capacity, outage = sweep_layout(config, n_mbs, network)
    return n_mbs, network, capacity, outage


_sweep_task = sweep_task  # the name used before the engines existed


def stderr_progress(message: str) -> None:
    """Default progress sink: one line on stderr."""
    print(message, file=sys.stderr, flush=True)


def run_sweep(
    config: SweepConfig,
    workers: int | None = None,
    progress: Callable[[str], None] | None = stderr_progress,
    *,
    engine: "Engine | None" = None,
    store: "ResultStore | None" = None,
    bar: bool = False,
) -> SweepResult:
    """Run the study, in parallel over layouts.

    :param workers: worker processes of the default local pool (None: ``os.cpu_count()``); 1 runs in this
        process. Ignored when ``engine`` is given.
    :param progress: sink of the progress lines (None: silent); at most about 20 lines plus the last.
    :param engine: where the tasks run (:mod:`.engine`); None: a :class:`~.engine.PoolEngine` of ``workers``,
        closed on return (an engine given by the caller stays open).
    :param store: results already computed are read from it and skipped, new ones appended as they arrive.
    :param bar: a tqdm progress bar on stderr instead of the lines (when tqdm is installed).
    """
    durations = config.durations()
    shape = (len(config.mbs_counts), config.networks, durations.size, len(config.methods))
    capacity, outage = np.full(shape, np.nan), np.full(shape, np.nan)
    row = {n_mbs: i for i, n_mbs in enumerate(config.mbs_counts)}
    done = store.load() if store is not None else {}
    for (n_mbs, network), (cap, out) in done.items():
        if n_mbs in row and network < config.networks:
            capacity[row[n_mbs], network], outage[row[n_mbs], network] = cap, out
    tasks = [
        (config, n_mbs, j) for n_mbs in config.mbs_counts for j in range(config.networks) if (n_mbs, j) not in done
    ]
    own_engine = engine is None
    if engine is None:
        engine = PoolEngine(workers)
    reporter = Progress(config.layouts, initial=config.layouts - len(tasks), sink=progress, bar=bar)
    try:
        for n_mbs, network, cap, out in engine.map_unordered(sweep_task, tasks):
            capacity[row[n_mbs], network], outage[row[n_mbs], network] = cap, out
            if store is not None:
                store.append(n_mbs, network, cap, out)
            reporter.update(f"{n_mbs} MBSs, seed {config.seed(n_mbs, network)}")
    finally:
        reporter.close()
        if own_engine:
            engine.close()
    return SweepResult(config, durations, config.methods, capacity, outage)
