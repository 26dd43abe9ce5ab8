"""Files of the study: results CSVs and the markdown summary."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from .findings import Finding
from .sweep import METHOD_LABELS, SweepResult

#: Columns of ``results.csv``: one row per (MBS count, T, method), statistics over the layouts.
RESULT_COLUMNS = (
    "n_mbs", "duration_s", "method", "networks", "capacity_mean", "capacity_std", "outage_mean", "outage_std",
)
#: Columns of ``results_per_layout.csv``: one row per (MBS count, layout, T, method).
PER_LAYOUT_COLUMNS = ("n_mbs", "seed", "duration_s", "method", "capacity", "outage")
#: The summary table shows T every this many seconds (plus the first and last swept T).
SUMMARY_T_EVERY_S = 40.0


def write_results_csv(result: SweepResult, path: str | Path) -> None:
    """Means and standard deviations over layouts (capacity in bps/Hz, outage as a probability)."""
    cap_mean, cap_std = result.mean("capacity"), result.std("capacity")
    out_mean, out_std = result.mean("outage"), result.std("outage")
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(RESULT_COLUMNS)
        for i, n_mbs in enumerate(result.config.mbs_counts):
            for t, duration in enumerate(result.durations_s):
                for m, method in enumerate(result.methods):
                    writer.writerow([
                        n_mbs, f"{duration:g}", method, result.config.networks, f"{cap_mean[i, t, m]:.9g}",
                        f"{cap_std[i, t, m]:.9g}", f"{out_mean[i, t, m]:.9g}", f"{out_std[i, t, m]:.9g}",
                    ])


def write_per_layout_csv(result: SweepResult, path: str | Path) -> None:
    """Every layout's figures, to recompute any statistic."""
    config = result.config
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(PER_LAYOUT_COLUMNS)
        for i, n_mbs in enumerate(config.mbs_counts):
            for j in range(config.networks):
                for t, duration in enumerate(result.durations_s):
                    for m, method in enumerate(result.methods):
                        writer.writerow([
                            n_mbs, config.seed(n_mbs, j), f"{duration:g}", method,
                            f"{result.capacity[i, j, t, m]:.9g}", f"{result.outage[i, j, t, m]:.9g}",
                        ])


def summary_durations(durations_s: np.ndarray) -> np.ndarray:
    """Indices of the T shown in the summary table: first, every SUMMARY_T_EVERY_S, last."""
    keep = np.isclose(np.mod(durations_s, SUMMARY_T_EVERY_S), 0.0) | np.isclose(
        np.mod(durations_s, SUMMARY_T_EVERY_S), SUMMARY_T_EVERY_S)
    keep[0] = keep[-1] = True
    return np.flatnonzero(keep)


def summary_markdown(result: SweepResult, findings: Sequence[Finding], wall_s: float, workers: int) -> str:
    """The markdown summary: run parameters, the table of means, and the findings."""
    config, mission = result.config, result.config.mission
    labels = [METHOD_LABELS[m] for m in result.methods]
    t = result.durations_s
    seeds = ", ".join(
        f"{n}: {config.seed(n, 0)}..{config.seed(n, config.networks - 1)}" for n in config.mbs_counts
    )
    lines = [
        "# UAV-assisted cellular network: the paper's study",
        "",
        f"- {config.networks} random layouts per MBS count {list(config.mbs_counts)}, {config.n_ues} UEs each "
        f"(seeds by MBS count {seeds});",
        f"- T = {t[0]:g} s (minimum feasible) to {t[-1]:g} s in steps of {config.step_s:g} s "
        f"(delta = {mission.delta:g} s, grid {mission.grid.nx} x {mission.grid.ny} at {mission.grid_step:g} m);",
        "- raw DP paths are evaluated at their waypoints, the smoothed PF path at t = i * delta;",
        f"- wall time {wall_s:.1f} s with {workers} worker process(es).",
        "",
        "## Mean over layouts",
        "",
        "Capacity: mean per-UE spectral efficiency, bps/Hz. Outage: fraction of (UE, sample) pairs below "
        f"{mission.outage_threshold:g} bps/Hz, in %. Every T is in `results.csv`.",
        "",
        "| MBSs | T [s] | " + " | ".join(f"cap. {lab}" for lab in labels) + " | "
        + " | ".join(f"out. {lab} [%]" for lab in labels) + " |",
        "|" + "---:|" * (2 + 2 * len(labels)),
    ]
    cap, out = result.mean("capacity"), result.mean("outage")
    for i, n_mbs in enumerate(config.mbs_counts):
        for k in summary_durations(t):
            best_cap = int(np.argmax(cap[i, k, :3])) if k > 0 else -1
            best_out = int(np.argmin(out[i, k, :3])) if k > 0 else -1
            caps = [f"**{v:.4f}**" if m == best_cap else f"{v:.4f}" for m, v in enumerate(cap[i, k])]
            outs = [f"**{v * 100:.2f}**" if m == best_out else f"{v * 100:.2f}" for m, v in enumerate(out[i, k])]
            lines.append(f"| {n_mbs} | {t[k]:g} | " + " | ".join(caps) + " | " + " | ".join(outs) + " |")
    lines += [
        "",
        "Bold: best of the three raw objectives in that row (none at the minimum T, where all paths coincide).",
        "",
        "## The paper's findings, checked",
        "",
        "| finding | holds here? | evidence |",
        "|---|---|---|",
    ]
    for finding in findings:
        lines.append(f"| {finding.claim} | {'yes' if finding.holds else '**no**'} | {finding.evidence} |")
    lines += [
        "",
        "Notes: 'holds' means in every compared (MBS count, T) mean; the per-layout counts show how often it "
        "holds for a single network. The MBS-count families are independent draws, so their differences mix "
        "the MBS count with layout variation (standard deviations in `results.csv`). The comparison with the "
        "paper is qualitative: the shapes and orderings, not its absolute values.",
        "",
    ]
    return "\n".join(lines)
