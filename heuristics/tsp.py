"""Exact, certified travelling salesman solver: closed tours and open paths.

Given ``n`` nodes with a symmetric distance matrix ``d`` (``d_ij = d_ji >= 0``,
the diagonal is ignored), :func:`solve_tsp` solves one of

* the closed tour: ``min_pi  sum_{k=0}^{n-1} d[pi_k, pi_{k+1 mod n}]`` over the
  cyclic orders ``pi`` of all nodes;
* the open path with fixed ends ``s != t``: ``min_pi sum_{k=0}^{n-2}
  d[pi_k, pi_{k+1}]`` over orders with ``pi_0 = s`` and ``pi_{n-1} = t``;
* the open path with a free end: as above with only ``pi_0 = s`` fixed (or
  only ``pi_{n-1} = t``, solved as the reversed path from ``t``).

Two exact methods are available:

``"dp"``
    Held-Karp dynamic programming, ``O(2^m m^2)`` time and ``O(2^m m)``
    memory for ``m`` free nodes (``m = n - 1`` for tours and free-end paths,
    ``n - 2`` with fixed ends); see :func:`_held_karp`.
``"ilp"``
    The symmetric edge formulation solved by HiGHS with subtour elimination
    cuts added in rounds; see :func:`_solve_ilp`. Returns a proven lower bound
    also when stopped by the time limit.

A result is *certified*: ``lower_bound`` is a proven lower bound on the
optimum (the optimum itself for ``"dp"``, an LP or MIP dual bound of a
relaxation for ``"ilp"``), and ``proven_optimal`` is true only when the tour
is proven optimal (exhaustive DP, or HiGHS reporting optimality with
``mip_rel_gap = 0`` for a model whose solution is a single tour). ILP bounds
are exact up to HiGHS's tolerances (primal and dual feasibility ``1e-7`` for
LPs, ``mip_feasibility_tolerance = 1e-6``); for integer matrices they are
rounded up to the next integer (after subtracting ``1e-6``), which is valid
because every tour then has an integer length. Reported lengths are always
recomputed from the matrix along ``order``.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from seamless.errors import InputError

if TYPE_CHECKING:
    import highspy

__all__ = ["TourResult", "solve_tsp", "path_length", "DP_AUTO_MAX_FREE", "DP_MAX_FREE"]

Method = Literal["auto", "dp", "ilp"]

DP_AUTO_MAX_FREE = 12
"""``method="auto"`` uses Held-Karp when at most this many nodes are free.

A node is free unless it is a fixed end (node 0 plays the fixed start of a
closed tour), so ``"auto"`` uses DP for closed tours and free-end paths of up
to 13 nodes and for fixed-end paths of up to 14. Chosen by measurement on
uniform random points (closed tours, 5 instances per size, one 2-core
machine): DP takes 1.0 ms at n = 10, 3.4 ms at 12, 6-7 ms at 13, 15 ms at 14,
77 ms at 16 and 0.85 s at 19, roughly doubling per node, while the ILP takes
5-20 ms from n = 8 to 18, mostly HiGHS overhead. DP is faster up to 12 free
nodes, the two are even at 13, and the ILP wins beyond.
"""

DP_MAX_FREE = 18
"""Largest number of free nodes accepted by ``method="dp"``.

At 18 free nodes the tables take about 45 MB (``2^18 x 18`` floats and bytes),
the peak with work arrays is about 85 MB, and the solve takes about 0.8 s.
"""

_TOL = 1e-6  # violation tolerance of subtour cuts, and support threshold
_MIP_ABS_GAP = 1e-9


@dataclass(frozen=True)
class TourResult:
    """A tour or path with a proven lower bound on the optimum.

    Attributes
    ----------
    order
        Node indices in visiting order. A closed tour starts at node 0 and does
        not repeat it at the end (its direction is chosen so that
        ``order[1] < order[-1]``); a path runs from its start to its end.
    length
        ``sum d[order[k], order[k+1]]``, plus ``d[order[-1], order[0]]`` for a
        closed tour, computed from the distance matrix.
    lower_bound
        A proven lower bound on the optimal length; equals ``length`` when
        ``proven_optimal``.
    proven_optimal
        Whether ``order`` is proven optimal.
    gap
        ``(length - lower_bound) / length``, 0 when ``length`` is 0.
    method
        ``"dp"``, ``"ilp"`` or ``"trivial"`` (at most one tour exists).
    wall_s
        Wall-clock seconds spent in :func:`solve_tsp`.
    iterations
        Cut rounds of the ILP (LP and MIP solves that were followed by a
        separation); 0 for the other methods.
    """

    order: tuple[int, ...]
    length: float
    lower_bound: float
    proven_optimal: bool
    gap: float
    method: str
    wall_s: float
    iterations: int


# --------------------------------------------------------------------------
# Input
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Problem:
    """A validated instance: ``kind`` is ``"closed"``, ``"fixed"`` or ``"free"``."""

    d: np.ndarray
    kind: str
    start: int  # first node (0 for closed tours)
    end: int  # last node for "fixed", -1 otherwise
    integral: bool

    @property
    def n(self) -> int:
        return self.d.shape[0]

    @property
    def free_nodes(self) -> list[int]:
        """Nodes whose position is not fixed (the DP's subset ground set)."""
        fixed = {self.start, self.end}
        return [v for v in range(self.n) if v not in fixed]


def _distance_matrix(points: np.ndarray | None, dist: np.ndarray | None) -> np.ndarray:
    if (points is None) == (dist is None):
        raise InputError("points/dist", (points is not None, dist is not None), "give exactly one of points and dist")
    if points is not None:
        try:
            p = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            raise InputError("points", points, "must be an (n, 2) array of numbers") from None
        if p.size == 0:
            p = p.reshape(0, 2)
        if p.ndim != 2 or p.shape[1] != 2:
            raise InputError("points", p.shape, "must have shape (n, 2)")
        if not np.isfinite(p).all():
            raise InputError("points", p, "must be finite")
        diff = p[:, None, :] - p[None, :, :]
        return np.sqrt((diff**2).sum(axis=-1))
    try:
        d = np.array(dist, dtype=float)
    except (TypeError, ValueError):
        raise InputError("dist", dist, "must be an (n, n) array of numbers") from None
    if d.size == 0:
        d = d.reshape(0, 0)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise InputError("dist", d.shape, "must be a square (n, n) matrix")
    if not np.isfinite(d).all():
        raise InputError("dist", d, "must be finite (no NaN or inf)")
    if (d < 0).any():
        i, j = np.argwhere(d < 0)[0]
        raise InputError(f"dist[{i}, {j}]", float(d[i, j]), "distances must be non-negative")
    scale = float(d.max()) if d.size else 0.0
    asym = np.abs(d - d.T)
    if asym.size and asym.max() > 1e-9 * max(scale, 1.0):
        i, j = np.unravel_index(int(asym.argmax()), asym.shape)
        raise InputError(
            f"dist[{i}, {j}]", float(d[i, j]), f"matrix must be symmetric, dist[{j}, {i}] = {float(d[j, i])!r}"
        )
    d = 0.5 * (d + d.T)
    np.fill_diagonal(d, 0.0)
    return d


def _node(field: str, value: object, n: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(field, value, "must be an integer node index")
    if not 0 <= int(value) < n:
        raise InputError(field, value, f"must be a node index in 0..{n - 1}")
    return int(value)


# --------------------------------------------------------------------------
# Public entry point
# --------------------------------------------------------------------------


def solve_tsp(
    points: np.ndarray | None = None,
    dist: np.ndarray | None = None,
    *,
    start: int | None = None,
    end: int | None = None,
    time_limit: float | None = None,
    method: Method = "auto",
) -> TourResult:
    """Shortest closed tour, or shortest Hamiltonian path, with a proven bound.

    Parameters
    ----------
    points
        ``(n, 2)`` coordinates; distances are Euclidean (unrounded). Give
        either ``points`` or ``dist``.
    dist
        ``(n, n)`` symmetric matrix of finite non-negative distances; the
        diagonal is not used. Asymmetry up to ``1e-9 * max(1, max d)`` is
        averaged away (``(d + d.T) / 2``), larger asymmetry is an error.
    start, end
        Both ``None``: closed tour. ``start`` and ``end`` (distinct): open path
        from ``start`` to ``end`` through all nodes. Only ``start``: open path
        from ``start`` ending anywhere; only ``end``: open path ending at
        ``end`` starting anywhere.
    time_limit
        Wall-clock seconds for the ILP, passed to every HiGHS solve as the
        time remaining. When it runs out the best tour known and the best
        proven bound are returned with ``proven_optimal=False``. The initial
        tour construction (tens of ms at n = 100) and Held-Karp are not
        interrupted. ``None``: no limit.
    method
        ``"dp"`` (Held-Karp; at most :data:`DP_MAX_FREE` free nodes),
        ``"ilp"``, or ``"auto"``: DP when at most :data:`DP_AUTO_MAX_FREE`
        nodes are free, else ILP. Instances with a single possible tour are
        answered directly (``method="trivial"``) whatever is asked.

    Returns
    -------
    TourResult

    Raises
    ------
    InputError
        On a malformed matrix or point set, a bad ``start``/``end``
        (out of range, not an integer, ``start == end``), a non-positive
        ``time_limit``, an unknown ``method``, or ``"dp"`` on too large an
        instance.

    Examples
    --------
    >>> r = solve_tsp(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    >>> r.order, r.length, r.proven_optimal
    ((0, 1, 2, 3), 4.0, True)
    """
    t0 = time.perf_counter()
    d = _distance_matrix(points, dist)
    n = d.shape[0]
    if method not in ("auto", "dp", "ilp"):
        raise InputError("method", method, "must be 'auto', 'dp' or 'ilp'")
    if time_limit is not None:
        if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float, np.number)):
            raise InputError("time_limit", time_limit, "must be a number of seconds or None")
        if not (math.isfinite(time_limit) and time_limit > 0):
            raise InputError("time_limit", time_limit, "must be positive and finite")
    s = None if start is None else _node("start", start, n)
    t = None if end is None else _node("end", end, n)
    if s is not None and s == t:
        raise InputError("end", end, "must differ from start (use start=end=None for a closed tour)")

    reverse = False
    if s is None and t is not None:  # path ending at t == reversed path from t
        s, t, reverse = t, None, True
    if s is None:
        kind, s, t = "closed", 0, -1
    elif t is None:
        kind, t = "free", -1
    else:
        kind = "fixed"
    integral = bool(np.all(d == np.round(d)))
    prob = _Problem(d=d, kind=kind, start=s, end=t, integral=integral)

    free = len(prob.free_nodes)
    deadline = None if time_limit is None else t0 + float(time_limit)
    iterations = 0
    if _is_trivial(prob):
        order, lb, proven, used = _trivial_order(prob), None, True, "trivial"
    elif method == "dp" or (method == "auto" and free <= DP_AUTO_MAX_FREE):
        if free > DP_MAX_FREE:
            raise InputError("method", method, f"dp handles at most {DP_MAX_FREE} free nodes, this instance has {free}")
        order, lb, proven, used = _held_karp(prob), None, True, "dp"
    else:
        order, lb, proven, iterations = _solve_ilp(prob, deadline)
        used = "ilp"

    length = path_length(d, order, closed=kind == "closed")
    if proven or lb is None:
        lower = length
    else:
        lower = min(lb, length)
    if reverse:
        order = order[::-1]
    gap = 0.0 if length == 0 else (length - lower) / length
    return TourResult(
        order=tuple(int(v) for v in order),
        length=length,
        lower_bound=float(lower),
        proven_optimal=bool(proven),
        gap=float(gap),
        method=used,
        wall_s=time.perf_counter() - t0,
        iterations=iterations,
    )


def path_length(d: np.ndarray, order: Sequence[int], *, closed: bool) -> float:
    """``sum_k d[order[k], order[k+1]]``, plus the closing edge if ``closed``.

    Examples
    --------
    >>> d = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]])
    >>> path_length(d, [0, 1, 2], closed=False), path_length(d, [0, 1, 2], closed=True)
    (2.0, 4.0)
    """
    o = np.asarray(order, dtype=np.intp)
    if o.size < 2:
        return 0.0
    total = float(d[o[:-1], o[1:]].sum())
    if closed:
        total += float(d[o[-1], o[0]])
    return total


# --------------------------------------------------------------------------
# Trivial instances
# --------------------------------------------------------------------------


def _is_trivial(prob: _Problem) -> bool:
    """At most one tour (up to direction) exists."""
    return prob.n <= (3 if prob.kind in ("closed", "fixed") else 2)


def _trivial_order(prob: _Problem) -> list[int]:
    if prob.kind == "closed":
        return list(range(prob.n))
    inner = prob.free_nodes
    return [prob.start, *inner] + ([prob.end] if prob.kind == "fixed" else [])


def _canonical(order: list[int], prob: _Problem) -> list[int]:
    """Closed tours start at node 0 with ``order[1] < order[-1]``."""
    if prob.kind != "closed" or len(order) < 3:
        return order
    k = order.index(0)
    order = order[k:] + order[:k]
    if order[1] > order[-1]:
        order = [order[0], *order[:0:-1]]
    return order


# --------------------------------------------------------------------------
# Held-Karp
# --------------------------------------------------------------------------


def _held_karp(prob: _Problem) -> list[int]:
    """Held-Karp dynamic programming, vectorised over subsets of equal size.

    With first node ``s`` and free nodes ``U = (u_0, ..., u_{m-1})``, let
    ``f(S, j)`` for ``S`` a subset of ``{0..m-1}`` and ``j`` in ``S`` be the
    length of a shortest path that starts at ``s``, visits exactly
    ``{u_i : i in S}`` and ends at ``u_j``:

    .. math::

        f(\\{j\\}, j) = d_{s u_j}, \\qquad
        f(S, j) = \\min_{k \\in S \\setminus \\{j\\}} f(S \\setminus \\{j\\}, k) + d_{u_k u_j}.

    The optimum is ``min_j f(U, j) + c_j`` with ``c_j = d_{u_j s}`` (closed
    tour from ``s = 0``), ``d_{u_j t}`` (path to the fixed end ``t``) or 0
    (free end). Subsets are bit masks; all ``(S, j)`` with ``|S| = k`` are
    computed in one numpy step from the layer ``k - 1``.
    """
    d, s = prob.d, prob.start
    U = np.array(prob.free_nodes, dtype=np.intp)
    m = U.size
    if m == 0:
        return _trivial_order(prob)
    dU = d[np.ix_(U, U)]
    full = 1 << m
    f = np.full((full, m), np.inf)
    parent = np.full((full, m), -1, dtype=np.int8)
    bits = np.arange(m)
    f[1 << bits, bits] = d[s, U]

    masks = np.arange(full, dtype=np.int32)
    member = ((masks[:, None] >> bits[None, :].astype(np.int32)) & 1).astype(bool)  # (full, m)
    size = member.sum(axis=1)
    by_size = np.argsort(size, kind="stable")
    bounds = np.searchsorted(size[by_size], np.arange(m + 2))
    chunk = max(1, (1 << 20) // m)  # rows of (pair, m) candidates per step
    for k in range(2, m + 1):
        layer = by_size[bounds[k] : bounds[k + 1]]
        rows, cols = np.nonzero(member[layer])
        S, j = layer[rows], cols
        for a in range(0, S.size, chunk):
            Sa, ja = S[a : a + chunk], j[a : a + chunk]
            cand = f[Sa ^ (1 << ja)] + dU[:, ja].T  # (pairs, m): previous end k
            best = cand.argmin(axis=1)
            f[Sa, ja] = cand[np.arange(Sa.size), best]
            parent[Sa, ja] = best

    if prob.kind == "closed":
        close = d[U, s]
    elif prob.kind == "fixed":
        close = d[U, prob.end]
    else:
        close = np.zeros(m)
    j = int(np.argmin(f[full - 1] + close))
    mask, back = full - 1, []
    while True:
        back.append(int(U[j]))
        pj = int(parent[mask, j])
        mask ^= 1 << j
        if mask == 0:
            break
        j = pj
    order = [s, *back[::-1]] + ([prob.end] if prob.kind == "fixed" else [])
    return _canonical(order, prob)


# --------------------------------------------------------------------------
# Upper bounds: nearest neighbour, 2-opt, subtour patching
# --------------------------------------------------------------------------


def _nearest_neighbour(prob: _Problem) -> list[int]:
    d = prob.d
    left = np.ones(prob.n, dtype=bool)
    left[prob.start] = False
    if prob.kind == "fixed":
        left[prob.end] = False
    order = [prob.start]
    while left.any():
        row = np.where(left, d[order[-1]], np.inf)
        v = int(np.argmin(row))
        order.append(v)
        left[v] = False
    if prob.kind == "fixed":
        order.append(prob.end)
    return order


def _local_search(prob: _Problem, order: list[int]) -> list[int]:
    """2-opt and Or-opt local search that keeps the fixed ends.

    The order is handled as a sequence ``seq`` whose first and last entries
    stay in place (a closed tour as ``order + [order[0]]``, a free-end path
    with a movable last entry). Moves, each applied when it shortens the
    sequence by more than ``1e-10 * max d``:

    * 2-opt: reversing ``seq[i+1..j]`` replaces the edges ``(seq_i, seq_{i+1})``
      and ``(seq_j, seq_{j+1})`` by ``(seq_i, seq_j)`` and
      ``(seq_{i+1}, seq_{j+1})``; with a free end, reversing the tail
      ``seq[i+1..]`` replaces ``(seq_i, seq_{i+1})`` by ``(seq_i, seq_last)``.
    * Or-opt: a segment of 1 to 3 consecutive inner nodes is moved, possibly
      reversed, between two other consecutive nodes (or after a free end).
    """
    d = prob.d
    seq = list(order) + ([order[0]] if prob.kind == "closed" else [])
    if len(seq) < 4:
        return order
    free_end = prob.kind == "free"
    eps = 1e-10 * max(1.0, float(d.max()))
    while True:
        seq = _two_opt_pass(d, seq, free_end, eps)
        seq, moved = _or_opt_pass(d, seq, free_end, eps)
        if not moved:
            break
    return _canonical([int(v) for v in seq[: prob.n]], prob)


def _two_opt_pass(d: np.ndarray, seq: list[int], free_end: bool, eps: float) -> list[int]:
    """2-opt moves until none improves (see :func:`_local_search`)."""
    arr = np.array(seq, dtype=np.intp)
    L = arr.size
    improved = True
    while improved:
        improved = False
        for i in range(L - 2):
            a, b = arr[i], arr[i + 1]
            c, e = arr[i + 2 : L - 1], arr[i + 3 : L]
            delta = d[a, c] + d[b, e] - d[a, b] - d[c, e]
            if free_end:
                delta = np.append(delta, d[a, arr[-1]] - d[a, b])
            if delta.size == 0:
                continue
            k = int(np.argmin(delta))
            if delta[k] < -eps:
                j = i + 2 + k  # last reversed position
                arr[i + 1 : j + 1] = arr[i + 1 : j + 1][::-1].copy()
                improved = True
    return arr.tolist()


def _or_opt_pass(d: np.ndarray, seq: list[int], free_end: bool, eps: float) -> tuple[list[int], bool]:
    """Or-opt moves until none improves (see :func:`_local_search`)."""
    moved_any = False
    improved = True
    while improved:
        improved = False
        L = len(seq)
        last_inner = L - 1 if free_end else L - 2  # last position that may move
        for seg in (1, 2, 3):
            i = 1
            while i + seg - 1 <= last_inner:
                arr = np.array(seq, dtype=np.intp)
                first, final = arr[i], arr[i + seg - 1]
                prev = arr[i - 1]
                if i + seg < L:
                    nxt = arr[i + seg]
                    gain = d[prev, first] + d[final, nxt] - d[prev, nxt]
                else:  # the segment is the free tail
                    gain = d[prev, first]
                rest = np.concatenate([arr[:i], arr[i + seg :]])
                u, v = rest[:-1], rest[1:]
                fwd = d[u, first] + d[final, v] - d[u, v]
                rev = d[u, final] + d[first, v] - d[u, v]
                cost = np.minimum(fwd, rev)
                if i + seg < L:
                    cost[i - 1] = np.inf  # reinsertion in place
                if free_end:  # append after the free end
                    cost = np.append(cost, min(d[rest[-1], first], d[rest[-1], final]))
                k = int(np.argmin(cost))
                if cost[k] - gain < -eps:
                    segment = arr[i : i + seg].tolist()
                    if k == rest.size - 1:  # after the free end
                        if d[rest[-1], final] < d[rest[-1], first]:
                            segment.reverse()
                    elif rev[k] < fwd[k]:
                        segment.reverse()
                    rest_list = rest.tolist()
                    seq = rest_list[: k + 1] + segment + rest_list[k + 1 :]
                    improved = moved_any = True
                    L = len(seq)
                else:
                    i += 1
    return seq, moved_any


# --------------------------------------------------------------------------
# ILP
# --------------------------------------------------------------------------


class _CycleModel:
    """The instance as a Hamiltonian cycle problem on ``N`` nodes.

    * closed tour: the instance itself (``N = n``);
    * fixed ends ``s, t``: the edge ``{s, t}`` is given cost 0 and fixed to 1.
      For ``n >= 3`` a Hamiltonian ``s``-``t`` path never uses ``{s, t}``, so
      Hamiltonian cycles through ``{s, t}`` are exactly these paths closed by
      it, with equal cost. No node is added and every subtour cut keeps the
      form ``x(delta(S)) >= 2``.
    * free end from ``s``: a dummy node ``D = n`` joined to every node by a
      cost-0 edge, with ``{D, s}`` fixed to 1 (``N = n + 1``). A cycle through
      ``D`` is a path from ``s`` to the other neighbour of ``D``.
    """

    def __init__(self, prob: _Problem) -> None:
        self.prob = prob
        n = prob.n
        if prob.kind == "free":
            N = n + 1
            C = np.zeros((N, N))
            C[:n, :n] = prob.d
            fixed = (prob.start, n)
        else:
            N = n
            C = prob.d.copy()
            fixed = None
            if prob.kind == "fixed":
                C[prob.start, prob.end] = C[prob.end, prob.start] = 0.0
                fixed = (prob.start, prob.end)
        self.N, self.C, self.fixed = N, C, fixed
        I, J = np.triu_indices(N, k=1)
        self.I, self.J = I.astype(np.int32), J.astype(np.int32)
        eid = np.full((N, N), -1, dtype=np.int64)
        eid[I, J] = eid[J, I] = np.arange(I.size)
        self.eid = eid
        self.fixed_edge = -1 if fixed is None else int(eid[fixed])

    def cycle_of(self, order: list[int]) -> list[int]:
        return list(order) + ([self.prob.n] if self.prob.kind == "free" else [])

    def order_of(self, cycle: list[int]) -> list[int]:
        """A Hamiltonian cycle of the model back to an order of the instance."""
        prob = self.prob
        if prob.kind == "closed":
            return _canonical(list(cycle), prob)
        anchor = prob.n if prob.kind == "free" else prob.end
        k = cycle.index(prob.start)
        cyc = cycle[k:] + cycle[:k]
        if cyc[1] == anchor:  # walk away from the fixed edge
            cyc = [cyc[0], *cyc[:0:-1]]
        assert cyc[-1] == anchor
        return cyc[:-1] if prob.kind == "free" else cyc

    def x_of(self, cycle: list[int]) -> np.ndarray:
        c = np.asarray(cycle)
        x = np.zeros(self.I.size)
        x[self.eid[c, np.roll(c, -1)]] = 1.0
        return x

    def cost(self, cycle: list[int]) -> float:
        c = np.asarray(cycle)
        return float(self.C[c, np.roll(c, -1)].sum())

    def cut_row(self, S: np.ndarray) -> np.ndarray:
        """Edge indices of ``delta(S)``."""
        inside = np.zeros(self.N, dtype=bool)
        inside[S] = True
        return np.flatnonzero(inside[self.I] != inside[self.J]).astype(np.int32)

    def components(self, x: np.ndarray, threshold: float) -> list[np.ndarray]:
        on = x > threshold
        g = coo_matrix((x[on], (self.I[on], self.J[on])), shape=(self.N, self.N))
        k, label = connected_components(g, directed=False)
        return [np.flatnonzero(label == c) for c in range(k)]

    def cycles(self, x: np.ndarray) -> list[list[int]]:
        """The cycles of an integral degree-2 solution."""
        adj: list[list[int]] = [[] for _ in range(self.N)]
        for e in np.flatnonzero(x > 0.5):
            adj[self.I[e]].append(int(self.J[e]))
            adj[self.J[e]].append(int(self.I[e]))
        seen = np.zeros(self.N, dtype=bool)
        out = []
        for v0 in range(self.N):
            if seen[v0]:
                continue
            cyc, prev, v = [v0], -1, v0
            seen[v0] = True
            while True:
                nxt = [w for w in adj[v] if w != prev]
                if not nxt or seen[nxt[0]]:
                    break
                prev, v = v, nxt[0]
                cyc.append(v)
                seen[v] = True
            out.append(cyc)
        return out

    def patch(self, cycles: list[list[int]]) -> list[int]:
        """Merge cycles into one by the cheapest 2-exchanges (never removing the fixed edge)."""
        C = self.C
        cycles = [list(c) for c in cycles]
        fixed = set(self.fixed) if self.fixed else None
        while len(cycles) > 1:
            cycles.sort(key=len)
            A = np.array(cycles[0])
            best = (np.inf, None)
            for bi in range(1, len(cycles)):
                B = np.array(cycles[bi])
                a1, a2 = A, np.roll(A, -1)  # edge a1 -> a2
                b1, b2 = B, np.roll(B, -1)
                base = C[a1, a2][:, None] + C[b1, b2][None, :]
                d1 = C[a1[:, None], b1[None, :]] + C[a2[:, None], b2[None, :]] - base
                d2 = C[a1[:, None], b2[None, :]] + C[a2[:, None], b1[None, :]] - base
                if fixed is not None:
                    bad_a = np.array([{u, v} == fixed for u, v in zip(a1, a2)])
                    bad_b = np.array([{u, v} == fixed for u, v in zip(b1, b2)])
                    bad = bad_a[:, None] | bad_b[None, :]
                    d1, d2 = np.where(bad, np.inf, d1), np.where(bad, np.inf, d2)
                for which, dd in ((1, d1), (2, d2)):
                    ia, ib = np.unravel_index(int(np.argmin(dd)), dd.shape)
                    if dd[ia, ib] < best[0]:
                        best = (dd[ia, ib], (bi, which, int(ia), int(ib)))
            _, (bi, which, ia, ib) = best
            A_list, B_list = cycles[0], cycles[bi]
            path_a = A_list[ia + 1 :] + A_list[: ia + 1]  # a2 ... a1
            path_b = B_list[ib + 1 :] + B_list[: ib + 1]  # b2 ... b1
            merged = path_a + (path_b[::-1] if which == 1 else path_b)
            cycles = [merged] + [c for k, c in enumerate(cycles) if k not in (0, bi)]
        return cycles[0]


def _stoer_wagner_cuts(W: np.ndarray, limit: float) -> list[np.ndarray]:
    """Sets ``S`` with ``w(delta(S)) < limit`` among the Stoer-Wagner phase cuts.

    Stoer-Wagner contracts the graph ``N - 1`` times; each phase orders the
    (contracted) vertices by maximum adjacency and the last vertex ``t`` gives
    the cut ``(members(t), rest)``, which is a minimum ``s``-``t`` cut for the
    last two vertices. The global minimum cut is the lightest phase cut, so if
    none is below ``limit`` no subtour cut is violated; every light phase cut
    found on the way is returned as a cut to add.
    """
    W = W.copy()
    N = W.shape[0]
    members: list[list[int]] = [[v] for v in range(N)]
    alive = np.ones(N, dtype=bool)
    cuts: list[np.ndarray] = []
    for _ in range(N - 1):
        idx = np.flatnonzero(alive)
        added = ~alive.copy()
        w = np.zeros(N)
        prev = last = int(idx[0])
        added[last] = True
        w += W[last]
        cut_value = 0.0
        for _ in range(idx.size - 1):
            v = int(np.argmax(np.where(added, -np.inf, w)))
            cut_value = w[v]
            added[v] = True
            w += W[v]
            prev, last = last, v
        if cut_value < limit:
            cuts.append(np.array(members[last]))
        W[prev] += W[last]
        W[:, prev] += W[:, last]
        W[prev, prev] = 0.0
        W[last] = 0.0
        W[:, last] = 0.0
        members[prev].extend(members[last])
        alive[last] = False
    return cuts


def _new_highs() -> highspy.Highs:
    """A silent ``highspy.Highs``; the once-per-process banner is kept off stdout."""
    import highspy

    from seamless.highs import highs_threads

    highs_threads(None)  # HiGHS's default thread count (reset if a formulation asked for another)
    global _BANNER_DONE
    if _BANNER_DONE:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        try:
            saved = os.dup(1)
        except OSError:
            saved = None
        try:
            if saved is not None:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.close(devnull)
            h = highspy.Highs()
        finally:
            if saved is not None:
                os.dup2(saved, 1)
                os.close(saved)
        _BANNER_DONE = True
    h.setOptionValue("output_flag", False)
    return h


_BANNER_DONE = False


def _degree_bound(prob: _Problem) -> float:
    """Lower bound from node degrees: every node pays half its cheapest edges.

    A tour gives node ``v`` two edges and a path gives its ends one, so with
    ``a_v <= b_v`` the two cheapest edges at ``v`` the length is at least
    ``sum_v (a_v + b_v) / 2`` (closed), minus ``(b_s + b_t) / 2`` (fixed
    ends), minus ``b_s / 2 + max_{v != s} b_v / 2`` (free end).
    """
    d = prob.d.copy()
    np.fill_diagonal(d, np.inf)
    two = np.sort(d, axis=1)[:, :2]
    a, b = two[:, 0], two[:, 1]
    total = float((a + b).sum()) / 2
    if prob.kind == "fixed":
        total -= (b[prob.start] + b[prob.end]) / 2
    elif prob.kind == "free":
        others = np.delete(b, prob.start)
        total -= (b[prob.start] + float(others.max())) / 2
    return max(0.0, total)


def _solve_ilp(prob: _Problem, deadline: float | None, *, lp_cuts: bool = True) -> tuple[list[int], float, bool, int]:
    r"""Symmetric edge formulation with subtour elimination cuts, solved by HiGHS.

    On the cycle model of :class:`_CycleModel` (nodes ``V``, ``|V| = N``, all
    edges ``E`` of the complete graph, costs ``c_e``, optional fixed edge
    ``f``):

    .. math::

        \min \sum_{e \in E} c_e x_e \quad \text{s.t.} \quad
        x(\delta(v)) = 2 \;\; (v \in V), \qquad
        x(\delta(S)) \ge 2 \;\; (S \in \mathcal{S}), \qquad
        x_f = 1, \qquad x_e \in \{0, 1\},

    where the family of cuts ``\mathcal{S}`` grows in rounds. One HiGHS model
    is kept throughout: cut rows are appended, integrality is switched on and
    off, columns are fixed by bound changes.

    1. *Upper bound*: nearest neighbour, then 2-opt and Or-opt.
    2. *LP rounds* (if ``lp_cuts``): solve the LP relaxation; add
       ``x(delta(S)) >= 2`` for every connected component ``S`` of the
       support graph if it is disconnected, else for every Stoer-Wagner phase
       cut of weight ``< 2 - 1e-6`` (exact separation); repeat until no cut is
       violated. Then fix ``x_e = 0`` for every edge whose reduced cost
       ``r_e`` satisfies ``z_LP + r_e > U`` (``U`` the best tour length):
       any solution with ``x_e = 1`` costs at least ``z_LP + r_e``, so no tour
       of length ``<= U`` is cut off.
    3. *MIP rounds*: make ``x`` integer and solve with ``mip_rel_gap = 0``,
       ``mip_abs_gap = 1e-9`` from the best tour (a MIP start). If the
       solution is one cycle and HiGHS reports optimal, it is an optimal tour:
       the model is a relaxation of the TSP restricted to the tours of length
       ``<= U``, which contain an optimum. Otherwise add a cut for each of its
       cycles, patch the cycles into a tour and improve it (a new upper
       bound), redo the LP rounds of step 2, and re-solve.

    Every model solved is a relaxation, so each LP optimum, MIP optimum and
    MIP dual bound ``z`` proves ``OPT >= min(z, U)``; the best, and the
    degree bound of :func:`_degree_bound`, is returned (the caller caps it at
    the tour's length). With a deadline, every HiGHS call gets the remaining
    time and the loop stops when it runs out.

    Returns
    -------
    tuple
        ``(order, lower_bound, proven_optimal, rounds)``; ``rounds`` counts the
        LP and MIP solves followed by a separation.
    """
    import highspy

    model = _CycleModel(prob)
    N, ne = model.N, model.I.size
    closed = prob.kind == "closed"
    optimal = highspy.HighsModelStatus.kOptimal
    columns = np.arange(ne, dtype=np.int32)

    def bound(value: float) -> float:
        if not np.isfinite(value):
            return -np.inf
        return float(math.ceil(value - 1e-6)) if prob.integral else float(value)

    best = _local_search(prob, _nearest_neighbour(prob))
    best_len = path_length(prob.d, best, closed=closed)
    lb = bound(_degree_bound(prob))
    rounds = 0

    h = _new_highs()
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", _MIP_ABS_GAP)
    h.setOptionValue("random_seed", 0)
    lower = np.zeros(ne)
    upper = np.ones(ne)
    if model.fixed_edge >= 0:
        lower[model.fixed_edge] = 1.0
    no_int, no_float = np.zeros(0, np.int32), np.zeros(0)
    h.addCols(ne, model.C[model.I, model.J], lower, upper, 0, no_int, no_int, no_float)
    incident = np.concatenate([np.flatnonzero((model.I == v) | (model.J == v)) for v in range(N)])
    starts = np.arange(N, dtype=np.int32) * (N - 1)  # N - 1 edges at each node
    h.addRows(N, np.full(N, 2.0), np.full(N, 2.0), incident.size, starts, incident.astype(np.int32), np.ones(incident.size))

    def run() -> bool:
        left = np.inf if deadline is None else deadline - time.perf_counter()
        if left <= 0:
            return False
        h.setOptionValue("time_limit", float(min(left, 1e30)))
        h.run()
        return True

    def add_cuts(sets: list[np.ndarray]) -> int:
        seen: set[tuple[int, ...]] = set()
        rows = []
        for S in sets:
            if 0 in S:  # one constraint per cut: name it by the side without node 0
                S = np.setdiff1d(np.arange(N), S)
            key = tuple(S.tolist())
            if 2 <= len(key) <= N - 2 and key not in seen:
                seen.add(key)
                rows.append(model.cut_row(S))
        if rows:
            idx = np.concatenate(rows)
            st = np.cumsum([0] + [r.size for r in rows[:-1]]).astype(np.int32)
            k = len(rows)
            h.addRows(k, np.full(k, 2.0), np.full(k, np.inf), idx.size, st, idx, np.ones(idx.size))
        return len(rows)

    def fix_by_reduced_cost(z: float, rc: np.ndarray) -> None:
        margin = 1e-6 * max(1.0, abs(best_len))
        out = np.flatnonzero((rc > best_len - z + margin) & (lower == 0) & (upper > 0)).astype(np.int32)
        if out.size:
            upper[out] = 0.0
            h.changeColsBounds(out.size, out, np.zeros(out.size), np.zeros(out.size))

    def lp_rounds() -> None:
        nonlocal lb, rounds
        h.changeColsIntegrality(ne, columns, np.zeros(ne, dtype=np.uint8))
        while run() and h.getModelStatus() == optimal:
            z = h.getInfo().objective_function_value
            lb = max(lb, bound(z))
            solution = h.getSolution()
            x = np.asarray(solution.col_value)
            comps = model.components(x, _TOL)
            if len(comps) > 1:
                sets = comps
            else:
                W = np.zeros((N, N))
                W[model.I, model.J] = x
                sets = _stoer_wagner_cuts(W + W.T, 2.0 - _TOL)
            rounds += 1
            if not add_cuts(sets):
                fix_by_reduced_cost(z, np.asarray(solution.col_dual))
                break
        h.changeColsIntegrality(ne, columns, np.ones(ne, dtype=np.uint8))

    if lp_cuts:
        lp_rounds()
    proven = False
    h.changeColsIntegrality(ne, columns, np.ones(ne, dtype=np.uint8))
    while True:
        mip_start = highspy.HighsSolution()
        mip_start.col_value = list(model.x_of(model.cycle_of(best)))
        mip_start.value_valid = True
        h.setSolution(mip_start)
        if not run():
            break
        status, info = h.getModelStatus(), h.getInfo()
        lb = max(lb, bound(info.mip_dual_bound))
        if info.primal_solution_status != 2:  # kSolutionStatusFeasible
            break
        x = np.round(np.asarray(h.getSolution().col_value))
        degree = np.bincount(model.I, x, N) + np.bincount(model.J, x, N)
        if not np.array_equal(degree, np.full(N, 2.0)):  # not a 2-factor: stop unproven
            break
        cycles = model.cycles(x)
        if len(cycles) == 1:
            order = model.order_of(cycles[0])
            length = path_length(prob.d, order, closed=closed)
            if status == optimal or length < best_len:
                best, best_len = order, length
            proven = status == optimal
            break
        if status == optimal:
            lb = max(lb, bound(info.objective_function_value))
        rounds += 1
        add_cuts([np.array(c) for c in cycles])
        order = _local_search(prob, model.order_of(model.patch(cycles)))
        length = path_length(prob.d, order, closed=closed)
        if length < best_len:
            best, best_len = order, length
        if status != optimal:
            break
        if lp_cuts:
            lp_rounds()
    return _canonical(best, prob), float(lb), proven, rounds
