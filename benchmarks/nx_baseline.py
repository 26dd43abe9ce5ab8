"""A networkx baseline of the DP: the longest path of the time-expanded graph (benchmark only, not product code).

Nodes are ``(i, s)`` for step ``i = 0..N`` and grid cell ``s``, kept only when
``s`` is reachable from L_s in ``i`` moves and L_f is reachable from ``s`` in
``N - i`` moves. An edge ``(i, s) -> (i + 1, s + a)`` exists for every available
action ``a`` and carries ``C(s + a) + shift``. With ``shift > -min C`` every
weight is positive, and since every kept node has a kept predecessor and
successor, the longest path of the DAG is a full L_s -> L_f path of N moves:
the DP's optimum, ``J = C(L_s) + length - N * shift``.
"""
from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np


@dataclass(frozen=True)
class TimeExpandedGraph:
    """The DAG and what is needed to read a path back.

    :param graph: nodes are ints ``i * nx * ny + iy * nx + ix``; edge attribute ``weight``.
    :param shift: added to every edge weight, reward units.
    :param shape: ``(ny, nx)`` of the grid.
    """

    graph: nx.DiGraph
    shift: float
    shape: tuple[int, int]

    def cells(self, path: list[int]) -> np.ndarray:
        """(N+1, 2) cells ``(ix, iy)`` of a node path."""
        ny, nx_ = self.shape
        flat = np.asarray(path, dtype=np.int64) % (nx_ * ny)
        return np.column_stack([flat % nx_, flat // nx_])


def _dilate(mask: np.ndarray, actions: tuple[tuple[int, int], ...], sign: int) -> np.ndarray:
    """Cells reachable in one action (``sign=1``) or from which ``mask`` is reachable in one (``sign=-1``)."""
    ny, nx_ = mask.shape
    out = np.zeros_like(mask)
    for dx, dy in actions:
        dx, dy = sign * dx, sign * dy
        out[max(0, dy):ny + min(0, dy), max(0, dx):nx_ + min(0, dx)] |= \
            mask[max(0, -dy):ny + min(0, -dy), max(0, -dx):nx_ + min(0, -dx)]
    return out


def build_graph(
    reward: np.ndarray, n_steps: int, start: tuple[int, int], goal: tuple[int, int],
    actions: tuple[tuple[int, int], ...],
) -> TimeExpandedGraph:
    """The pruned time-expanded graph of the DP of doc/model.md (reward ``[iy, ix]``, cells ``(ix, iy)``)."""
    reward = np.asarray(reward, dtype=np.float64)
    ny, nx_ = reward.shape
    size = nx_ * ny
    forward = np.zeros((n_steps + 1, ny, nx_), dtype=bool)
    backward = np.zeros_like(forward)
    forward[0, start[1], start[0]] = True
    backward[n_steps, goal[1], goal[0]] = True
    for i in range(1, n_steps + 1):
        forward[i] = _dilate(forward[i - 1], actions, 1)
        backward[n_steps - i] = _dilate(backward[n_steps - i + 1], actions, -1)
    alive = forward & backward
    shift = 1.0 - min(0.0, float(reward.min()))
    graph = nx.DiGraph()
    steps, iys, ixs = np.nonzero(alive[:-1])
    for dx, dy in actions:
        tx, ty = ixs + dx, iys + dy
        inside = (tx >= 0) & (tx < nx_) & (ty >= 0) & (ty < ny)
        i, sx, sy, tx, ty = steps[inside], ixs[inside], iys[inside], tx[inside], ty[inside]
        keep = alive[i + 1, ty, tx]
        i, sx, sy, tx, ty = i[keep], sx[keep], sy[keep], tx[keep], ty[keep]
        u = i * size + sy * nx_ + sx
        v = (i + 1) * size + ty * nx_ + tx
        w = reward[ty, tx] + shift
        graph.add_weighted_edges_from(zip(u.tolist(), v.tolist(), w.tolist()))
    return TimeExpandedGraph(graph=graph, shift=shift, shape=(ny, nx_))


def longest_path_cells(teg: TimeExpandedGraph) -> np.ndarray:
    """(N+1, 2) cells of networkx's ``dag_longest_path`` of the graph."""
    return teg.cells(nx.dag_longest_path(teg.graph, weight="weight"))


def build_graph_schedule(
    rewards: np.ndarray, start: tuple[int, int], goal: tuple[int, int], actions: tuple[tuple[int, int], ...],
    allowed: dict[int, np.ndarray] | None = None,
) -> TimeExpandedGraph:
    """The pruned time-expanded graph of a time-varying reward schedule ``C_j`` (n+1, ny, nx).

    As :func:`build_graph`, but the edge into ``(j, s)`` carries ``C_j(s) + shift``; a cell whose reward
    is ``-inf`` at step j, or that ``allowed[j]`` excludes, is no node. The remainder of a mission is
    this graph from the committed cell (``J = C_0(start) + length - n * shift``).
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    n_steps = rewards.shape[0] - 1
    ny, nx_ = rewards.shape[1:]
    size = nx_ * ny
    usable = np.isfinite(rewards)
    for j, mask in (allowed or {}).items():
        usable[j] &= mask
    forward = np.zeros((n_steps + 1, ny, nx_), dtype=bool)
    backward = np.zeros_like(forward)
    forward[0, start[1], start[0]] = usable[0, start[1], start[0]]
    backward[n_steps, goal[1], goal[0]] = usable[n_steps, goal[1], goal[0]]
    for i in range(1, n_steps + 1):
        forward[i] = _dilate(forward[i - 1], actions, 1) & usable[i]
        backward[n_steps - i] = _dilate(backward[n_steps - i + 1], actions, -1) & usable[n_steps - i]
    alive = forward & backward
    finite = rewards[alive]
    shift = 1.0 - min(0.0, float(finite.min()) if finite.size else 0.0)
    graph = nx.DiGraph()
    steps, iys, ixs = np.nonzero(alive[:-1])
    for dx, dy in actions:
        tx, ty = ixs + dx, iys + dy
        inside = (tx >= 0) & (tx < nx_) & (ty >= 0) & (ty < ny)
        i, sx, sy, tx, ty = steps[inside], ixs[inside], iys[inside], tx[inside], ty[inside]
        keep = alive[i + 1, ty, tx]
        i, sx, sy, tx, ty = i[keep], sx[keep], sy[keep], tx[keep], ty[keep]
        u = i * size + sy * nx_ + sx
        v = (i + 1) * size + ty * nx_ + tx
        w = rewards[i + 1, ty, tx] + shift
        graph.add_weighted_edges_from(zip(u.tolist(), v.tolist(), w.tolist()))
    return TimeExpandedGraph(graph=graph, shift=shift, shape=(ny, nx_))
