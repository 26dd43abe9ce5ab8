"""Files of the study: results CSVs and the markdown summary."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from .findings import Finding
from .store import PER_LAYOUT_COLUMNS
from .sweep import METHOD_LABELS, SweepResult

#: Columns of ``results.csv``: one row per (MBS count, T, method), statistics over the layouts.
RESULT_COLUMNS = (
    "n_mbs", "duration_s", "method", "networks", "capacity_mean", "capacity_std", "outage_mean", "outage_std",
    "capacity_ci95", "outage_ci95",
)
#: The summary table shows T every this many seconds (plus the first and last swept T).
SUMMARY_T_EVERY_S = 40.0


def write_results_csv(result: SweepResult, path: str | Path) -> None:
    """Means, standard deviations (ddof 0) and 95 % t-interval half-widths over layouts.

    Capacity in bps/Hz, outage as a probability; the interval of a mean is ``mean +- ci95``.
    """
    cap_mean, cap_std, cap_ci = result.mean("capacity"), result.std("capacity"), result.ci95("capacity")
    out_mean, out_std, out_ci = result.mean("outage"), result.std("outage"), result.ci95("outage")
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(RESULT_COLUMNS)
        for i, n_mbs in enumerate(result.config.mbs_counts):
            for t, duration in enumerate(result.durations_s):
                for m, method in enumerate(result.methods):
                    writer.writerow([
                        n_mbs, f"{duration:g}", method, result.config.networks, f"{cap_mean[i, t, m]:.9g}",
                        f"{cap_std[i, t, m]:.9g}", f"{out_mean[i, t, m]:.9g}", f"{out_std[i, t, m]:.9g}",
                        f"{cap_ci[i, t, m]:.9g}", f"{out_ci[i, t, m]:.9g}",
                    ])


def write_per_layout_csv(result: SweepResult, path: str | Path) -> None:
    """Every layout's figures, to recompute any statistic (the columns of the resumable store, exact floats)."""
    config = result.config
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(PER_LAYOUT_COLUMNS)
        for i, n_mbs in enumerate(config.mbs_counts):
            for j in range(config.networks):
                for t, duration in enumerate(result.durations_s):
                    for m, method in enumerate(result.methods):
                        writer.writerow([
                            n_mbs, j, config.seed(n_mbs, j), f"{duration:g}", method,
                            repr(float(result.capacity[i, j, t, m])), repr(float(result.outage[i, j, t, m])),
                        ])


def summary_durations(durations_s: np.ndarray) -> np.ndarray:
    """Indices of the T shown in the summary table: first, every SUMMARY_T_EVERY_S, last."""
    keep = np.isclose(np.mod(durations_s, SUMMARY_T_EVERY_S), 0.0) | np.isclose(
        np.mod(durations_s, SUMMARY_T_EVERY_S), SUMMARY_T_EVERY_S)
    keep[0] = keep[-1] = True
    return np.flatnonzero(keep)


def _cell(mean: float, half: float, scale: float, digits: int, bold: bool) -> str:
    text = f"{mean * scale:.{digits}f}"
    text = f"**{text}**" if bold else text
    return text if not np.isfinite(half) else f"{text} ± {half * scale:.{digits}f}"


def summary_markdown(
    result: SweepResult, findings: Sequence[Finding], wall_s: float, engine: str | int, resumed: int = 0,
) -> str:
    """The markdown summary: run parameters, the tables of means with 95 % CIs, and the findings.

    :param engine: where the sweep ran (an engine's description, or a worker count).
    :param resumed: layouts read from the results file of an earlier run rather than computed.
    """
    config, mission = result.config, result.config.mission
    labels = [METHOD_LABELS[m] for m in result.methods]
    t = result.durations_s
    if config.design == "paired":
        design = (f"paired design: layout j of every MBS count has seed {config.seed(config.mbs_counts[0], 0)} + j, "
                  f"the same {config.n_ues} UEs and the same first MBSs, each extra MBS added to the "
                  f"{config.base_mbs}-MBS network")
    else:
        seeds = ", ".join(
            f"{n}: {config.seed(n, 0)}..{config.seed(n, config.networks - 1)}" for n in config.mbs_counts
        )
        design = f"independent design: one draw per MBS count (seeds {seeds})"
    engine_text = f"{engine} worker process(es)" if isinstance(engine, int) else str(engine)
    lines = [
        "# UAV-assisted cellular network: the paper's study",
        "",
        f"- {config.networks} random layouts per MBS count {list(config.mbs_counts)}, {config.n_ues} UEs each; "
        f"{design};",
        f"- T = {t[0]:g} s to {t[-1]:g} s in steps of {config.step_s:g} s "
        f"(minimum feasible {config.t_min_s:g} s, delta = {mission.delta:g} s, grid {mission.grid.nx} x "
        f"{mission.grid.ny} at {mission.grid_step:g} m);",
        "- raw DP paths are evaluated at their waypoints, the smoothed PF path at t = i * delta;",
        f"- wall time {wall_s:.1f} s on {engine_text}"
        + (f"; {resumed} layouts resumed from an earlier run's results file." if resumed else "."),
        "",
        "## Mean over layouts, with 95 % confidence intervals",
        "",
        f"Mean ± half-width of its 95 % Student t interval over the {config.networks} layouts "
        "(t_{0.975, n-1} s / sqrt(n)). Every T is in `results.csv` (column `*_ci95`).",
    ]
    cap, out = result.mean("capacity"), result.mean("outage")
    cap_ci, out_ci = result.ci95("capacity"), result.ci95("outage")
    raw = [m for m, name in enumerate(result.methods) if name in ("pf", "sum_rate", "p5")]
    for title, mean, half, scale, digits, best in (
        ("Capacity: mean per-UE spectral efficiency, bps/Hz.", cap, cap_ci, 1.0, 4, np.argmax),
        (f"Outage: fraction of (UE, sample) pairs below {mission.outage_threshold:g} bps/Hz, in %.", out, out_ci,
         100.0, 2, np.argmin),
    ):
        lines += ["", title, "", "| MBSs | T [s] | " + " | ".join(labels) + " |", "|" + "---:|" * (2 + len(labels))]
        for i, n_mbs in enumerate(config.mbs_counts):
            for k in summary_durations(t):
                top = raw[int(best(mean[i, k, raw]))] if k > 0 and len(raw) > 1 else -1
                cells = [_cell(mean[i, k, m], half[i, k, m], scale, digits, m == top) for m in range(len(labels))]
                lines.append(f"| {n_mbs} | {t[k]:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Bold: best mean of the raw objectives in that row (none at the first T if it is the minimum, where all "
        "paths coincide).",
        "",
        "## The paper's findings, checked",
        "",
        "| finding | holds here? | evidence (margins: mean [95 % CI]) |",
        "|---|---|---|",
    ]
    for finding in findings:
        lines.append(f"| {finding.claim} | {'yes' if finding.holds else '**no**'} | {finding.evidence} |")
    pairing = (
        "The MBS-count comparison is paired (same UEs and first MBSs), its CI from the per-layout differences."
        if config.design == "paired"
        else "The MBS-count families are independent draws: their differences mix the MBS count with layout "
        "variation (Welch intervals)."
    )
    lines += [
        "",
        "Notes: 'holds' means in every compared (MBS count, T) mean; the per-layout counts show how often it "
        "holds for a single network, and 'CI > 0' counts the cases whose 95 % interval of the margin excludes "
        "zero. The comparisons across methods and T are paired (the same layouts), their intervals from the "
        f"per-layout differences. {pairing} The comparison with the paper is qualitative: the shapes and "
        "orderings, not its absolute values.",
        "",
    ]
    return "\n".join(lines)
