"""Checks, in the numbers of a sweep, of the paper's findings, with 95 % CIs on their margins.

Every check is computed on the means over layouts (and, where it is cheap to
say, on the individual layouts), for durations above the first: at the minimum
feasible duration every objective must fly the same straight line, so the
methods tie there by construction.

Margins are paired: the methods and durations are compared on the same layouts,
so a margin's interval is the t interval of the mean of the per-layout
differences (:func:`.stats.mean_ci`). The MBS counts are paired too in the
``paired`` design (the same UEs and first MBSs); in the ``independent`` design
their difference gets a Welch interval. A relative margin (in %) is the paired
difference over the mean of the reference, its interval scaled by the same
(reference mean) factor.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import SupportsIndex

import numpy as np

from .stats import mean_ci, welch_ci
from .sweep import METHOD_LABELS, SweepResult

#: Smoothed PF counts as "close" to raw PF within this relative capacity difference...
CLOSE_CAPACITY_REL = 0.05
#: ...and this absolute outage difference (probability).
CLOSE_OUTAGE_ABS = 0.02
#: Capacity "saturates" when its gain over the second half of the T range is below this fraction of the first half's.
SATURATION_RATIO = 0.5
#: Slack for comparisons of equal quantities computed along different paths, bps/Hz or probability.
SLACK = 1e-12
#: The raw DP objectives, compared among themselves.
RAW = ("pf", "sum_rate", "p5")


@dataclass(frozen=True)
class Finding:
    """One of the paper's claims and whether the sweep supports it.

    :param claim: the paper's finding, in words.
    :param holds: True if it holds in every compared case.
    :param evidence: the numbers behind the verdict, margins as ``mean [95 % CI]``.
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


def ci_text(mean: float, half: float, scale: float = 1.0, digits: int = 4, unit: str = "") -> str:
    """``+m [lo, hi]unit`` (scaled), or ``+m`` when the interval is undefined (one layout)."""
    m = mean * scale
    if not np.isfinite(half):
        return f"{m:+.{digits}f}{unit} (no CI: one layout)"
    h = half * scale
    return f"{m:+.{digits}f} [{m - h:+.{digits}f}, {m + h:+.{digits}f}]{unit}"


def _above_first(result: SweepResult) -> np.ndarray:
    return result.durations_s > result.durations_s[0]


def _missing(result: SweepResult, claim: str, *methods: str) -> Finding | None:
    absent = [m for m in methods if m not in result.methods]
    if absent:
        return Finding(claim, False, f"not checked: the sweep has no {', '.join(absent)} column")
    return None


def _where(result: SweepResult, i: SupportsIndex, k: SupportsIndex, t_offset: int = 0) -> str:
    later = result.durations_s[_above_first(result)] if t_offset else result.durations_s
    return f"{result.config.mbs_counts[i]} MBSs, T = {later[k]:g} s"


def _versus_best_other(values: np.ndarray, target: int, others: list[int], higher: bool) -> np.ndarray:
    """(A, N, T) per-layout margin of ``target`` over the other method with the best mean (positive: target better)."""
    mean = values.mean(axis=1)[..., others]  # (A, T, len(others))
    pick = np.asarray(others)[np.argmax(mean, axis=-1) if higher else np.argmin(mean, axis=-1)]  # (A, T)
    index = np.broadcast_to(pick[:, None, :, None], values.shape[:3] + (1,))
    other = np.take_along_axis(values, index, axis=3)[..., 0]
    return (values[..., target] - other) if higher else (other - values[..., target])


def _margin_summary(result: SweepResult, mean: np.ndarray, half: np.ndarray, scale: float, digits: int,
                    unit: str) -> str:
    """Smallest and largest mean margin over (MBS count, T) cases with their CIs, and how many CIs exclude 0."""
    lo = np.unravel_index(int(np.argmin(mean)), mean.shape)
    hi = np.unravel_index(int(np.argmax(mean)), mean.shape)
    positive = int(np.sum(mean - half > 0)) if np.isfinite(half).all() else 0
    return (
        f"smallest {ci_text(mean[lo], half[lo], scale, digits, unit)} ({_where(result, lo[0], lo[1], 1)}), "
        f"largest {ci_text(mean[hi], half[hi], scale, digits, unit)} ({_where(result, hi[0], hi[1], 1)}); "
        f"CI > 0 in {positive}/{mean.size}"
    )


def _sum_rate_highest_capacity(result: SweepResult) -> Finding:
    claim = "sum-rate gives the highest per-UE capacity"
    others = [m for m in RAW if m != "sum_rate" and m in result.methods]
    missing = _missing(result, claim, "sum_rate") or (
        None if others else Finding(claim, False, "not checked: no other raw objective swept"))
    if missing:
        return missing
    later = _above_first(result)
    if not later.any():
        return Finding(claim, False, "only the first duration was swept: all paths are the same")
    sr = result.methods.index("sum_rate")
    idx = [result.methods.index(m) for m in others]
    values = result.capacity[:, :, later]
    margin = _versus_best_other(values, sr, idx, higher=True)
    mean, half = mean_ci(margin, axis=1)
    layout_wins = values[..., sr] >= values[..., idx].max(axis=-1) - SLACK
    wins = mean >= -SLACK
    return Finding(
        claim,
        bool(wins.all()),
        f"highest mean capacity in {int(wins.sum())}/{wins.size} (MBS count, T > {result.durations_s[0]:g} s) "
        f"cases and for {int(layout_wins.sum())}/{layout_wins.size} single layouts; margin over the next best, "
        f"bps/Hz: {_margin_summary(result, mean, half, 1.0, 5, '')}. Expected by construction: capacity is the "
        "sum-rate objective divided by K (N+1).",
    )


def _pf_lowest_outage(result: SweepResult) -> Finding:
    claim = "PF gives the lowest outage"
    others = [m for m in RAW if m != "pf" and m in result.methods]
    missing = _missing(result, claim, "pf") or (
        None if others else Finding(claim, False, "not checked: no other raw objective swept"))
    if missing:
        return missing
    later = _above_first(result)
    if not later.any():
        return Finding(claim, False, "only the first duration was swept: all paths are the same")
    pf = result.methods.index("pf")
    idx = [result.methods.index(m) for m in others]
    values = result.outage[:, :, later]
    margin = _versus_best_other(values, pf, idx, higher=False)
    mean, half = mean_ci(margin, axis=1)
    layout_wins = values[..., pf] <= values[..., idx].min(axis=-1) + SLACK
    wins = mean >= -SLACK
    gaps = []
    for name, m in zip(others, idx):
        g_mean, g_half = mean_ci(values[..., m] - values[..., pf], axis=1)
        k = np.unravel_index(int(np.argmin(g_mean)), g_mean.shape)
        gaps.append(f"{METHOD_LABELS[name]} minus PF {g_mean.min() * 100:+.2f} to {g_mean.max() * 100:+.2f} "
                    f"(smallest {ci_text(g_mean[k], g_half[k], 100.0, 2)})")
    return Finding(
        claim,
        bool(wins.all()),
        f"lowest mean outage in {int(wins.sum())}/{wins.size} cases and for {int(layout_wins.sum())}/"
        f"{layout_wins.size} single layouts; margin over the next best, points: "
        f"{_margin_summary(result, mean, half, 100.0, 2, '')}; " + "; ".join(gaps) + " points.",
    )


def _capacity_rises_and_saturates(result: SweepResult) -> Finding:
    claim = "capacity rises with T and saturates"
    n_t = result.durations_s.size
    if n_t < 3:
        return Finding(claim, False, f"needs at least 3 durations, got {n_t}")
    cap = result.capacity  # (A, N, T, M)
    mean = result.mean("capacity")
    step_mean, step_half = mean_ci(np.diff(cap, axis=2), axis=1)  # (A, T-1, M)
    rising = step_mean >= -SLACK
    mid = n_t // 2
    first, second = mean[:, mid] - mean[:, 0], mean[:, -1] - mean[:, mid]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(first > 0, second / first, np.inf)
    saturates = ratio < SATURATION_RATIO
    # Per-layout saturation margin SATURATION_RATIO * first-half gain - second-half gain (> 0: saturating).
    sat_mean, sat_half = mean_ci(
        SATURATION_RATIO * (cap[:, :, mid] - cap[:, :, 0]) - (cap[:, :, -1] - cap[:, :, mid]), axis=1)
    gain_mean, gain_half = mean_ci(cap[:, :, -1] - cap[:, :, 0], axis=1)  # (A, M)
    total = (mean[:, -1] / mean[:, 0] - 1.0) * 100.0
    t = result.durations_s
    s = np.unravel_index(int(np.argmin(step_mean)), step_mean.shape)
    q = np.unravel_index(int(np.argmin(sat_mean)), sat_mean.shape)
    g = np.unravel_index(int(np.argmin(gain_mean)), gain_mean.shape)
    holds = bool(rising.all() and saturates.all() and (total > 0).all())
    return Finding(
        claim,
        holds,
        f"non-decreasing in {int(rising.sum())}/{rising.size} consecutive steps of T (all MBS counts and methods; "
        f"smallest mean step {ci_text(step_mean[s], step_half[s], 1.0, 5)} bps/Hz at "
        f"{result.config.mbs_counts[s[0]]} MBSs, T = {t[s[1]]:g} -> {t[s[1] + 1]:g} s, "
        f"{METHOD_LABELS[result.methods[s[2]]]}); gain from T = {t[0]:g} s to {t[-1]:g} s {total.min():+.1f}% to "
        f"{total.max():+.1f}% (smallest {ci_text(gain_mean[g], gain_half[g], 1.0, 4)} bps/Hz); gain over "
        f"{t[mid]:g}-{t[-1]:g} s is {ratio.min():.2f}-{ratio.max():.2f} of the gain over {t[0]:g}-{t[mid]:g} s "
        f"(saturating, i.e. < {SATURATION_RATIO:g}, in {int(saturates.sum())}/{saturates.size} MBS-count/method "
        f"curves; margin {SATURATION_RATIO:g} x first - second half, smallest "
        f"{ci_text(sat_mean[q], sat_half[q], 1.0, 5)} bps/Hz).",
    )


def _more_mbs_help(result: SweepResult) -> Finding:
    claim = "more MBSs help (higher capacity, lower outage)"
    counts = result.config.mbs_counts
    if len(counts) < 2:
        return Finding(claim, False, f"needs at least 2 MBS counts, got {list(counts)}")
    order = [int(i) for i in np.argsort(counts)]
    paired = result.config.design == "paired"
    cap, out = result.mean("capacity")[order], result.mean("outage")[order]
    cap_up = np.diff(cap, axis=0) > 0
    out_down = np.diff(out, axis=0) < 0
    steps = []
    for a, b in zip(order[:-1], order[1:]):
        parts = []
        for metric, sign, scale, digits, unit in (("capacity", 1.0, 1.0, 4, " bps/Hz"),
                                                  ("outage", -1.0, 100.0, 2, " points")):
            va, vb = getattr(result, metric)[a], getattr(result, metric)[b]  # (N, T, M)
            mean, half = mean_ci(sign * (vb - va), axis=0) if paired else welch_ci(sign * vb, sign * va, axis=0)
            k = np.unravel_index(int(np.argmin(mean)), mean.shape)
            significant = int(np.sum(mean - half > 0)) if np.isfinite(half).all() else 0
            what = "capacity gain" if metric == "capacity" else "outage drop"
            parts.append(f"{what} smallest {ci_text(mean[k], half[k], scale, digits, unit)} (T = "
                         f"{result.durations_s[k[0]]:g} s, {METHOD_LABELS[result.methods[k[1]]]}), CI > 0 in "
                         f"{significant}/{mean.size}")
        steps.append(f"{counts[a]} -> {counts[b]} MBSs: " + ", ".join(parts))
    gain = (cap[-1] / cap[0] - 1.0) * 100.0
    drop = (out[0] - out[-1]) * 100.0
    return Finding(
        claim,
        bool(cap_up.all() and out_down.all()),
        f"capacity higher with the next MBS count in {int(cap_up.sum())}/{cap_up.size} (T, method) cases, outage "
        f"lower in {int(out_down.sum())}/{out_down.size}; from {min(counts)} to {max(counts)} MBSs capacity "
        f"{gain.min():+.1f}% to {gain.max():+.1f}%, outage {-drop.max():+.1f} to {-drop.min():+.1f} points; "
        + "; ".join(steps) + (" (paired differences)." if paired else " (independent draws, Welch intervals)."),
    )


def _smoothing_is_close(result: SweepResult) -> Finding:
    claim = "Bezier-smoothed PF is close to raw PF"
    missing = _missing(result, claim, "pf", "pf_bezier")
    if missing:
        return missing
    pf, bez = result.methods.index("pf"), result.methods.index("pf_bezier")
    cap, out = result.mean("capacity"), result.mean("outage")
    rel = cap[..., bez] / cap[..., pf] - 1.0  # = mean(bez - pf) / mean(pf)
    _, d_cap_half = mean_ci(result.capacity[..., bez] - result.capacity[..., pf], axis=1)
    rel_half = d_cap_half / cap[..., pf]
    diff = out[..., bez] - out[..., pf]
    _, diff_half = mean_ci(result.outage[..., bez] - result.outage[..., pf], axis=1)
    holds = bool(np.abs(rel).max() <= CLOSE_CAPACITY_REL and np.abs(diff).max() <= CLOSE_OUTAGE_ABS)
    r = np.unravel_index(int(np.argmax(np.abs(rel))), rel.shape)
    o = np.unravel_index(int(np.argmax(np.abs(diff))), diff.shape)
    return Finding(
        claim,
        holds,
        f"smoothed minus raw PF capacity {rel.min() * 100:+.2f}% to {rel.max() * 100:+.2f}% (mean "
        f"{rel.mean() * 100:+.2f}%; largest {ci_text(rel[r], rel_half[r], 100.0, 2, '%')} at "
        f"{_where(result, r[0], r[1])}), outage {diff.min() * 100:+.2f} to {diff.max() * 100:+.2f} points (mean "
        f"{diff.mean() * 100:+.2f}; largest {ci_text(diff[o], diff_half[o], 100.0, 2)} at {_where(result, o[0], o[1])}); "
        f"'close' means within {CLOSE_CAPACITY_REL * 100:g}% and {CLOSE_OUTAGE_ABS * 100:g} points everywhere.",
    )
