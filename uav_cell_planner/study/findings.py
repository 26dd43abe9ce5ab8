"""Checks, in the numbers of a sweep, of the paper's findings.

Every check is computed on the means over layouts (and, where it is cheap to
say, on the individual layouts), for durations above the minimum: at the
minimum feasible duration every objective must fly the same straight line, so
the methods tie there by construction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sweep import SweepResult

#: Smoothed PF counts as "close" to raw PF within this relative capacity difference...
CLOSE_CAPACITY_REL = 0.05
#: ...and this absolute outage difference (probability).
CLOSE_OUTAGE_ABS = 0.02
#: Capacity "saturates" when its gain over the second half of the T range is below this fraction of the first half's.
SATURATION_RATIO = 0.5
#: Slack for comparisons of equal quantities computed along different paths, bps/Hz or probability.
SLACK = 1e-12


@dataclass(frozen=True)
class Finding:
    """One of the paper's claims and whether the sweep supports it.

    :param claim: the paper's finding, in words.
    :param holds: True if it holds in every compared case.
    :param evidence: the numbers behind the verdict.
    """

    claim: str
    holds: bool
    evidence: str


def check_findings(result: SweepResult) -> list[Finding]:
    """The five findings of the paper, checked on ``result``."""
    return [
        _sum_rate_highest_capacity(result),
        _pf_lowest_outage(result),
        _capacity_rises_and_saturates(result),
        _more_mbs_help(result),
        _smoothing_is_close(result),
    ]


def _above_minimum(result: SweepResult) -> np.ndarray:
    return result.durations_s > result.durations_s[0]


def _index(result: SweepResult, *methods: str) -> list[int]:
    return [result.methods.index(m) for m in methods]


def _sum_rate_highest_capacity(result: SweepResult) -> Finding:
    claim = "sum-rate gives the highest per-UE capacity"
    later = _above_minimum(result)
    pf, sr, p5 = _index(result, "pf", "sum_rate", "p5")
    if not later.any():
        return Finding(claim, False, "only the minimum duration was swept: all paths are the same")
    mean = result.mean("capacity")[:, later]
    wins = mean[..., sr] >= np.maximum(mean[..., pf], mean[..., p5]) - SLACK
    per_layout = result.capacity[:, :, later]
    layout_wins = per_layout[..., sr] >= np.maximum(per_layout[..., pf], per_layout[..., p5]) - SLACK
    margin = (mean[..., sr] / np.maximum(mean[..., pf], mean[..., p5]) - 1.0) * 100.0
    return Finding(
        claim,
        bool(wins.all()),
        f"highest mean capacity in {int(wins.sum())}/{wins.size} (MBS count, T > T_min) cases and for "
        f"{int(layout_wins.sum())}/{layout_wins.size} single layouts; margin over the best other objective "
        f"{margin.min():+.2f}% to {margin.max():+.2f}% (mean {margin.mean():+.2f}%). Expected by construction: "
        "capacity is the sum-rate objective divided by K (N+1).",
    )


def _pf_lowest_outage(result: SweepResult) -> Finding:
    claim = "PF gives the lowest outage"
    later = _above_minimum(result)
    pf, sr, p5 = _index(result, "pf", "sum_rate", "p5")
    if not later.any():
        return Finding(claim, False, "only the minimum duration was swept: all paths are the same")
    mean = result.mean("outage")[:, later]
    wins = mean[..., pf] <= np.minimum(mean[..., sr], mean[..., p5]) + SLACK
    per_layout = result.outage[:, :, later]
    layout_wins = per_layout[..., pf] <= np.minimum(per_layout[..., sr], per_layout[..., p5]) + SLACK
    gap_sr = (mean[..., sr] - mean[..., pf]) * 100.0
    gap_p5 = (mean[..., p5] - mean[..., pf]) * 100.0
    return Finding(
        claim,
        bool(wins.all()),
        f"lowest mean outage in {int(wins.sum())}/{wins.size} cases and for {int(layout_wins.sum())}/"
        f"{layout_wins.size} single layouts; sum-rate minus PF {gap_sr.min():+.2f} to {gap_sr.max():+.2f} "
        f"points, 5pSE minus PF {gap_p5.min():+.2f} to {gap_p5.max():+.2f} points.",
    )


def _capacity_rises_and_saturates(result: SweepResult) -> Finding:
    claim = "capacity rises with T and saturates"
    mean = result.mean("capacity")
    n_t = result.durations_s.size
    if n_t < 3:
        return Finding(claim, False, f"needs at least 3 durations, got {n_t}")
    steps = np.diff(mean, axis=1)  # (n_mbs, n_T - 1, n_methods)
    rising = steps >= -SLACK
    mid = n_t // 2
    first = mean[:, mid] - mean[:, 0]
    second = mean[:, -1] - mean[:, mid]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(first > 0, second / first, np.inf)
    saturates = ratio < SATURATION_RATIO
    total = (mean[:, -1] / mean[:, 0] - 1.0) * 100.0
    t = result.durations_s
    holds = bool(rising.all() and saturates.all() and (total > 0).all())
    return Finding(
        claim,
        holds,
        f"non-decreasing in {int(rising.sum())}/{rising.size} consecutive steps of T (all MBS counts and methods); "
        f"gain from T = {t[0]:g} s to {t[-1]:g} s {total.min():+.1f}% to {total.max():+.1f}%; gain over "
        f"{t[mid]:g}-{t[-1]:g} s is {ratio.min():.2f}-{ratio.max():.2f} of the gain over {t[0]:g}-{t[mid]:g} s "
        f"(saturating, i.e. < {SATURATION_RATIO:g}, in {int(saturates.sum())}/{saturates.size} MBS-count/method curves).",
    )


def _more_mbs_help(result: SweepResult) -> Finding:
    claim = "more MBSs help (higher capacity, lower outage)"
    counts = result.config.mbs_counts
    if len(counts) < 2:
        return Finding(claim, False, f"needs at least 2 MBS counts, got {list(counts)}")
    order = np.argsort(counts)
    cap = result.mean("capacity")[order]
    out = result.mean("outage")[order]
    cap_up = np.diff(cap, axis=0) > 0
    out_down = np.diff(out, axis=0) < 0
    gain = (cap[-1] / cap[0] - 1.0) * 100.0
    drop = (out[0] - out[-1]) * 100.0
    return Finding(
        claim,
        bool(cap_up.all() and out_down.all()),
        f"capacity higher with the next MBS count in {int(cap_up.sum())}/{cap_up.size} (T, method) cases, outage "
        f"lower in {int(out_down.sum())}/{out_down.size}; from {min(counts)} to {max(counts)} MBSs capacity "
        f"{gain.min():+.1f}% to {gain.max():+.1f}%, outage {-drop.max():+.1f} to {-drop.min():+.1f} points.",
    )


def _smoothing_is_close(result: SweepResult) -> Finding:
    claim = "Bezier-smoothed PF is close to raw PF"
    pf, bez = _index(result, "pf", "pf_bezier")
    cap, out = result.mean("capacity"), result.mean("outage")
    rel = (cap[..., bez] / cap[..., pf] - 1.0)
    diff = out[..., bez] - out[..., pf]
    holds = bool(np.abs(rel).max() <= CLOSE_CAPACITY_REL and np.abs(diff).max() <= CLOSE_OUTAGE_ABS)
    return Finding(
        claim,
        holds,
        f"smoothed minus raw PF capacity {rel.min() * 100:+.2f}% to {rel.max() * 100:+.2f}% (mean "
        f"{rel.mean() * 100:+.2f}%), outage {diff.min() * 100:+.2f} to {diff.max() * 100:+.2f} points (mean "
        f"{diff.mean() * 100:+.2f}); 'close' means within {CLOSE_CAPACITY_REL * 100:g}% and "
        f"{CLOSE_OUTAGE_ABS * 100:g} points everywhere.",
    )
