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
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from seamless.errors import InputError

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
        from heuristics.tsp_ilp import _solve_ilp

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
