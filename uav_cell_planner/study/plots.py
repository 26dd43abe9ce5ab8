"""Figures of the study: paths over the SIR heat map, and capacity / outage against T.

matplotlib is an optional extra (``requirements-plot.txt``), imported inside :func:`_new_figure`
(the rest of the package never needs it) and only through :class:`matplotlib.figure.Figure` with
the Agg canvas, so no pyplot state or display is involved.

The heat map is the SIR, dB, of the best MBS link of a receiver at UE height
at each raster point **without the UAV** (the network the UAV is to help); the
raster is finer than the decision grid (``HEATMAP_POINTS`` per axis) so that
the map is readable. With a single MBS there is no interferer and the SIR is
clipped at ``SIR_CLIP_DB``.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..core import Planner
from ..core.sir_map import mbs_sir_db
from .sweep import METHOD_LABELS

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .sweep import SweepResult

#: Raster points per axis of the SIR heat map.
HEATMAP_POINTS = 201
#: SIR values are clipped to [-SIR_CLIP_DB, SIR_CLIP_DB] dB for display.
SIR_CLIP_DB = 40.0
#: Figure size, inches, and resolution, dots per inch, of every PNG.
FIGSIZE = (6.4, 5.2)
DPI = 100

_COLOURS = {"pf": "tab:red", "sum_rate": "tab:blue", "p5": "tab:green", "pf_bezier": "tab:orange"}
_LINESTYLES = ("-", "--", ":", "-.")


def sir_map_db(planner: Planner, points: int = HEATMAP_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SIR of the best MBS link without the UAV on a ``points`` x ``points`` raster of the area.

    :returns: ``(xs_m (points,), ys_m (points,), sir_db (points, points))``, ``sir_db[iy, ix]``,
        receiver at the mission's UE height, clipped to +-``SIR_CLIP_DB``.
    """
    x_min, y_min, x_max, y_max = planner.mission.area
    xs, ys = np.linspace(x_min, x_max, points), np.linspace(y_min, y_max, points)
    sir_db = mbs_sir_db(planner.mission, planner.layout.mbs_xy, xs, ys)
    return xs, ys, np.clip(sir_db, -SIR_CLIP_DB, SIR_CLIP_DB)


def _new_figure() -> "Figure":
    from matplotlib.figure import Figure  # lazy: matplotlib is the optional plot extra

    return Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")


def _save(fig: "Figure", path_png: str | Path) -> None:
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")


def draw_heatmap(ax: "Axes", planner: Planner) -> None:
    """Draw the SIR heat map, the MBSs, the UEs and the start / goal of ``planner`` on ``ax``."""
    xs, ys, sir_db = sir_map_db(planner)
    mesh = ax.pcolormesh(xs, ys, sir_db, cmap="viridis", shading="auto", rasterized=True)
    ax.figure.colorbar(mesh, ax=ax, label="SIR of the best MBS link, no UAV [dB]")
    ue, mbs = planner.layout.ue_xy, planner.layout.mbs_xy
    ax.scatter(ue[:, 0], ue[:, 1], s=8, c="white", edgecolors="black", linewidths=0.3, label="UE", zorder=3)
    ax.scatter(mbs[:, 0], mbs[:, 1], s=90, marker="^", c="black", edgecolors="white", label="MBS", zorder=4)
    mission = planner.mission
    ax.plot(*mission.start, marker="o", ms=9, c="white", mec="black", ls="none", zorder=5)
    ax.plot(*mission.goal, marker="*", ms=13, c="white", mec="black", ls="none", zorder=5)
    x_min, y_min, x_max, y_max = mission.area
    pad = 0.02 * max(x_max - x_min, y_max - y_min)  # so that paths along the border stay visible
    ax.set_xlim(x_min - pad, x_max + pad)
    ax.set_ylim(y_min - pad, y_max + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")


def plot_paths(planner: Planner, paths: Mapping[str, np.ndarray], path_png: str | Path, title: str = "") -> None:
    """Write a PNG of labelled polylines over the SIR heat map of ``planner``'s layout.

    :param planner: gives the mission area, the layout and the radio parameters.
    :param paths: label -> (S, 2) positions, m, map frame (waypoints or a dense smoothed sample).
    :param path_png: output file, parent directories are created.
    :param title: figure title.
    """
    fig = _new_figure()
    ax = fig.add_subplot()
    draw_heatmap(ax, planner)
    by_label = {METHOD_LABELS[m]: c for m, c in _COLOURS.items()}  # same colours as the metric plots
    spare = ("tab:purple", "tab:pink", "tab:cyan", "tab:brown", "tab:olive", "tab:gray")
    for i, (label, xy) in enumerate(paths.items()):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        dense = xy.shape[0] > 4 * (planner.mission.n_steps + 1)  # a smoothed sample: no markers
        colour = by_label.get(label.split(" (")[0], spare[i % len(spare)])
        ax.plot(xy[:, 0], xy[:, 1], c=colour, lw=2.0, ls=_LINESTYLES[i % len(_LINESTYLES)],
                marker=None if dense else "o", ms=3, label=label, zorder=6)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    if title:
        ax.set_title(title, fontsize=10)
    _save(fig, path_png)


def plot_metric(
    result: "SweepResult",
    metric: str,
    methods: Sequence[str],
    path_png: str | Path,
    title: str = "",
) -> None:
    """Write a PNG of ``metric`` ('capacity' or 'outage'), mean over layouts, against T.

    One colour per method, one line style per MBS count; a shaded band is the 95 % t confidence
    interval of the mean (none with one layout). Methods the sweep lacks are skipped.
    """
    mean, half = result.mean(metric), result.ci95(metric)
    fig = _new_figure()
    ax = fig.add_subplot()
    for i, n_mbs in enumerate(result.config.mbs_counts):
        for method in methods:
            if method not in result.methods:
                continue
            m = result.methods.index(method)
            colour = _COLOURS.get(method, "black")
            ax.plot(result.durations_s, mean[i, :, m], c=colour,
                    ls=_LINESTYLES[i % len(_LINESTYLES)], lw=1.6, label=f"{METHOD_LABELS.get(method, method)}, {n_mbs} MBSs")
            if np.isfinite(half[i, :, m]).all():
                ax.fill_between(result.durations_s, mean[i, :, m] - half[i, :, m], mean[i, :, m] + half[i, :, m],
                                color=colour, alpha=0.10, lw=0)
    ax.set_xlabel("mission duration T [s]")
    ax.set_ylabel("mean per-UE capacity [bps/Hz]" if metric == "capacity" else "outage probability")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=len(result.config.mbs_counts))
    title = f"{title} (bands: 95 % CI of the mean)" if title else "bands: 95 % CI of the mean"
    ax.set_title(title, fontsize=10)
    _save(fig, path_png)
