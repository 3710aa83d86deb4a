r"""Min-max closed tours over an assignment of the CPs to the UAVs: the MILP behind the flight bounds.

Sets: CPs (*items*) :math:`t`, edges :math:`e = \{s, t\}` of the complete graph on
them, UAVs :math:`m`. Variables: :math:`y_{tm} \in \{0,1\}` (UAV *m* collects CP
*t*), :math:`x_{em} \in \{0,1,2\}` (edge *e* on *m*'s tour; 2 only for a tour of
two CPs), :math:`z_{tm} \in \{0,1\}` (*t* is *m*'s only CP: an empty tour), :math:`p_m \in \{0,1\}` (*m*'s tour has
exactly two CPs, the one case that flies an edge twice) and :math:`T`.

.. math::

    \min T \quad\text{s.t.}\quad \sum_m y_{tm} = 1                \qquad \text{(eq. 7: one collector per CP)}

    x_m(\delta(t)) = 2 (y_{tm} - z_{tm}),\ z_{tm} \le y_{tm},\ \sum_t z_{tm} \le 1,\
    \sum_t y_{tm} + (n - 1) \sum_t z_{tm} \le n                      \qquad \text{(a closed tour per UAV)}

    x_{em} \le 1 + p_m,\ x_{em} \le y_{sm} + p_m\ (s \in e),\ 2 p_m \le \sum_t y_{tm} \le 2 + (n - 2)(1 - p_m)
                                                                  \qquad \text{(an edge joins two of the tour's CPs)}

    x_m(\delta(S)) \ge 2 (y_{sm} + y_{tm} - 1) \quad s \in S \not\ni t \qquad \text{(no subtour; added as cuts)}

    T \ge \sum_e d_e x_{em} + \sum_t h_t y_{tm}                     \qquad \text{(one UAV's flight and collection do not overlap)}

    c\, T \ge \sum_m \Big(\sum_e w_e x_{em} + \sum_t g_t y_{tm}\Big)  \qquad \text{(aggregate rows, } \texttt{occupancy}\text{)}

:math:`d_e` is the flight time between the two CPs less ``2 POS_TOL``
(:func:`formulations.bounds.common.visit_distances`). Why a plan satisfies this:
order a UAV's CPs by the instant it first collects each; its path between
consecutive ones is at least their distance (it is within ``POS_TOL`` of each),
and it does not move while collecting, so ``T >= hover + path / v_max >= hover +
tour``.

With a free assignment the UAVs are interchangeable in every row, so a solution
may be relabelled with its groups ordered by their smallest CP and the empty
ones last: :math:`y_{tm} = 0` for :math:`m > t` and
:math:`y_{tm} \le \sum_{t' < t} y_{t', m-1}`. In region mode every CP is fixed to
its owner.

Subtour cuts are separated exactly on LP solutions (a Gomory-Hu tree per UAV
gives every pairwise minimum cut) and on integer solutions (the components of
each UAV's support, of every improving solution HiGHS found), and the MILP is
solved again with the new rows until its solution has no subtour. Every model
solved is a relaxation of the full model (it has a subset of its rows), so every
LP optimum and every MILP dual bound is a valid lower bound on the full model's
optimum; the best is kept. It is proven optimal when the MILP's solution has no
subtour and HiGHS proves it optimal (zero gap), or when a feasible point of the
full model (exact tours of some solution's groups) meets the bound.

A feasible point (angular sectors about the BS, improved by single-CP moves, with
exact tours) gives a MIP start and an upper value ``U``; after the root cut
rounds every column whose reduced cost lifts the LP above ``U`` is fixed at 0 (a
solution using it costs more than a point already known), and the bound is
capped at ``U``. Neither ever raises the bound above the model's optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from formulations.bounds.common import Deadline, Rows, new_highs
from seamless.highs import highs_threads
from heuristics.tsp import solve_tsp

__all__ = ["Aggregate", "ToursResult", "solve_tours"]

_EPS = 1e-6


@dataclass(frozen=True)
class Aggregate:
    r"""One aggregate row :math:`c\,T \ge \sum_m (\sum_e w_e x_{em} + \sum_t g_t y_{tm})`.

    ``w`` is an ``(n, n)`` symmetric matrix (seconds per use of the edge), ``g``
    an ``(n,)`` vector (seconds per item taken), ``c > 0``.
    """

    c: float
    w: np.ndarray
    g: np.ndarray
    name: str = ""


@dataclass(frozen=True)
class ToursResult:
    """The model's best proven bound, the best feasible point found, and how the solve went."""

    bound: float  # proven lower bound on the model's optimum
    upper: float | None  # value of the best feasible point found (exact tours of its groups)
    groups: tuple[tuple[int, ...], ...]  # that point's items per UAV
    optimal: bool  # bound meets upper
    status: str
    rounds: int
    cuts: int
    wall_s: float
    notes: tuple[str, ...] = field(default_factory=tuple)


class _Model:
    def __init__(self, D, hover, M, fixed, aggregates, threads, xy=None) -> None:
        n = len(hover)
        self.xy = None if xy is None else np.asarray(xy, float)
        self.n_items, self.M, self.D, self.hover, self.fixed, self.aggs = n, M, D, hover, fixed, aggregates
        self.free = fixed is None or all(v < 0 for v in fixed)
        I, J = np.triu_indices(n, k=1)
        self.I, self.J = I, J
        self.E = E = I.size
        self.eid = np.full((n, n), -1, dtype=np.int64)
        self.eid[I, J] = self.eid[J, I] = np.arange(E)
        self.cy, self.cz, self.cx = 1, 1 + n * M, 1 + 2 * n * M
        self.cp = 1 + 2 * n * M + E * M  # p_m: UAV m's tour has exactly two CPs
        self.ncol = self.cp + M
        h = self.h = new_highs(threads)
        cost = np.zeros(self.ncol)
        cost[0] = 1.0
        lo, hi = np.zeros(self.ncol), np.ones(self.ncol)
        hi[0] = np.inf
        hi[self.cx:self.cp] = 2.0
        if not self.free:
            for t, m0 in enumerate(fixed):
                if m0 >= 0:
                    for m in range(M):
                        lo[self.y(t, m)] = hi[self.y(t, m)] = 1.0 if m == m0 else 0.0
        else:
            for t in range(n):
                for m in range(t + 1, M):
                    hi[self.y(t, m)] = hi[self.z(t, m)] = 0.0
        e0 = np.zeros(0, np.int32)
        h.addCols(self.ncol, cost, lo, hi, 0, e0, e0, np.zeros(0))
        self.int_cols = np.arange(1, self.ncol, dtype=np.int32)
        rows = Rows()
        for t in range(n):
            rows.add([self.y(t, m) for m in range(M)], np.ones(M), 1.0, 1.0)
        if self.free:
            for m in range(1, M):
                for t in range(m, n):  # y_tm <= sum_{t' < t} y_{t', m-1}
                    rows.add([self.y(t, m)] + [self.y(s, m - 1) for s in range(t)], [1.0] + [-1.0] * t, hi=0.0)
        for m in range(M):
            for t in range(n):
                es = self.eid[t, np.arange(n) != t]
                rows.add([self.x(e, m) for e in es] + [self.y(t, m), self.z(t, m)],
                         [1.0] * len(es) + [-2.0, 2.0], 0.0, 0.0)
                rows.add([self.z(t, m), self.y(t, m)], [1.0, -1.0], hi=0.0)
            rows.add([self.z(t, m) for t in range(n)], np.ones(n), hi=1.0)
            rows.add([self.y(t, m) for t in range(n)] + [self.z(t, m) for t in range(n)],
                     [1.0] * n + [float(n - 1)] * n, hi=float(n))
            rows.add([0] + [self.x(e, m) for e in range(E)] + [self.y(t, m) for t in range(n)],
                     np.concatenate([[1.0], -D[I, J], -hover]), lo=0.0)
            # p_m = 1 only for a tour of exactly two CPs, the one case an edge is flown twice;
            # otherwise an edge on the tour joins two of its CPs: x_em <= y_am + p_m, x_em <= 1 + p_m
            ys = [self.y(t, m) for t in range(n)]
            rows.add(ys + [self.cp + m], [1.0] * n + [float(n - 2)], hi=float(n))
            rows.add(ys + [self.cp + m], [1.0] * n + [-2.0], lo=0.0)
            for e in range(E):
                rows.add([self.x(e, m), self.cp + m], [1.0, -1.0], hi=1.0)
                rows.add([self.x(e, m), self.y(int(I[e]), m), self.cp + m], [1.0, -1.0, -1.0], hi=0.0)
                rows.add([self.x(e, m), self.y(int(J[e]), m), self.cp + m], [1.0, -1.0, -1.0], hi=0.0)
        for a in aggregates:
            idx, val = [0], [a.c]
            for m in range(M):
                idx += [self.x(e, m) for e in range(E)] + [self.y(t, m) for t in range(n)]
                val += list(-a.w[I, J]) + list(-a.g)
            rows.add(idx, val, lo=0.0)
        rows.flush(h)

    def y(self, t: int, m: int) -> int:
        return self.cy + t * self.M + m

    def z(self, t: int, m: int) -> int:
        return self.cz + t * self.M + m

    def x(self, e: int, m: int) -> int:
        return self.cx + e * self.M + m

    def cut(self, rows: Rows, m: int, S: np.ndarray, s: int, t: int) -> None:
        """``x_m(delta(S)) >= 2 (y_sm + y_tm - 1)``; for every UAV when they are interchangeable."""
        inside = np.zeros(self.n_items, dtype=bool)
        inside[S] = True
        es = np.flatnonzero(inside[self.I] != inside[self.J])
        for mm in (range(self.M) if self.free else [m]):
            rows.add([self.x(e, mm) for e in es] + [self.y(s, mm), self.y(t, mm)],
                     [1.0] * len(es) + [-2.0, -2.0], lo=-2.0)

    def split(self, sol: np.ndarray):
        n, M = self.n_items, self.M
        y = sol[self.cy:self.cz].reshape(n, M)
        x = sol[self.cx:self.cx + self.E * M].reshape(self.E, M)
        return y, x

    def value_of(self, groups, tours) -> float:
        """The model's objective at the point given by these groups and tour orders."""
        T = 0.0
        agg = [0.0] * len(self.aggs)
        for g, t in zip(groups, tours):
            edges = [(t[i], t[(i + 1) % len(t)]) for i in range(len(t))] if len(t) >= 2 else []
            T = max(T, sum(self.D[a, b] for a, b in edges) + float(self.hover[g].sum()))
            for q, a in enumerate(self.aggs):
                agg[q] += sum(a.w[p, r] for p, r in edges) + float(a.g[g].sum())
        return max([T] + [agg[q] / a.c for q, a in enumerate(self.aggs)])

    def point(self, groups, tours, value: float, labels) -> np.ndarray:
        """The column vector of that point (a MIP start); ``labels[i]`` is group ``i``'s UAV."""
        sol = np.zeros(self.ncol)
        sol[0] = value
        for grp, t, m in zip(groups, tours, labels):
            for k in grp:
                sol[self.y(k, m)] = 1.0
            if len(grp) == 1:
                sol[self.z(grp[0], m)] = 1.0
            elif len(grp) == 2:
                sol[self.x(self.eid[grp[0], grp[1]], m)] = 2.0
                sol[self.cp + m] = 1.0
            else:
                for i in range(len(t)):
                    sol[self.x(self.eid[t[i], t[(i + 1) % len(t)]], m)] += 1.0
        return sol


def _tour(D: np.ndarray, group: list[int], dl: Deadline) -> list[int]:
    if len(group) <= 2:
        return list(group)
    left = dl.left()
    res = solve_tsp(dist=D[np.ix_(group, group)], time_limit=None if not np.isfinite(left) else max(left, 1.0))
    return [group[i] for i in res.order]


def _components(nodes: list[int], edges: list[tuple[int, int]]) -> list[np.ndarray]:
    adj = {k: [] for k in nodes}
    for a, b in edges:
        adj[a].append(b)
        adj[b].append(a)
    seen: set[int] = set()
    out = []
    for k0 in nodes:
        if k0 in seen:
            continue
        stack, comp = [k0], []
        seen.add(k0)
        while stack:
            a = stack.pop()
            comp.append(a)
            for b in adj[a]:
                if b not in seen:
                    seen.add(b)
                    stack.append(b)
        out.append(np.array(sorted(comp)))
    return out


class _Offer:
    """Evaluate a partition (lists of CPs) at its exact tours, and offer it as a feasible point."""

    def __init__(self, mdl: _Model, D: np.ndarray, dl: Deadline, offer) -> None:
        self.mdl, self.D, self.dl, self.offer = mdl, D, dl, offer
        self.cache: dict[tuple[int, ...], list[int]] = {}

    def tour(self, g: list[int]) -> list[int]:
        key = tuple(sorted(g))
        if key not in self.cache:
            self.cache[key] = _tour(self.D, list(key), self.dl)
        return self.cache[key]

    def value(self, groups: list[list[int]]) -> float:
        gs = [g for g in groups if g]
        return self.mdl.value_of(gs, [self.tour(g) for g in gs])

    def commit(self, groups: list[list[int]]) -> None:
        y = np.zeros((self.mdl.n_items, self.mdl.M), dtype=int)
        for m, g in enumerate(groups):
            y[g, m] = 1
        self.offer(y)


def _local_search(mdl: _Model, ev: _Offer, dl: Deadline, budget: float = 0.1) -> None:
    """A start for the free assignment: angular sectors about the BS of equal hover, then single-CP moves.

    Only a feasible point (an upper value of the model, a MIP start and the
    yardstick of reduced-cost fixing); it never enters the bound.
    """
    n, M = mdl.n_items, mdl.M
    stop = dl.elapsed() + (min(budget * dl.left(), 30.0) if np.isfinite(dl.left()) else 30.0)
    ang = np.arctan2(mdl.xy[:, 1], mdl.xy[:, 0]) if mdl.xy is not None else np.arange(n, dtype=float)
    order = list(np.argsort(ang))
    cum = np.cumsum(mdl.hover[order] + 1e-9)
    groups = [[] for _ in range(M)]
    for i, t in enumerate(order):
        groups[min(int(cum[i] / cum[-1] * M - 1e-9), M - 1)].append(int(t))
    best = ev.value(groups)
    improved = True
    while improved and dl.elapsed() < stop:
        improved = False
        for t in range(n):
            src = next(m for m in range(M) if t in groups[m])
            for dst in range(M):
                if dst == src or dl.elapsed() >= stop:
                    continue
                trial = [list(g) for g in groups]
                trial[src].remove(t)
                trial[dst].append(t)
                v = ev.value(trial)
                if v < best - 1e-9:
                    groups, best, improved = trial, v, True
                    break
    ev.commit(groups)


def _fix_by_reduced_cost(mdl: _Model, x: np.ndarray, rc: np.ndarray, z: float, upper: float) -> int:
    """Fix at 0 every column at 0 whose reduced cost lifts the LP above the best point's value.

    A solution with such a column positive costs at least ``z + rc`` (LP duality
    on a relaxation of the full model), more than a point already known, so no
    solution better than ``upper`` is lost; the bound reported is never above
    ``upper`` (it is capped there).
    """
    if not np.isfinite(upper):
        return 0
    margin = 1e-6 * max(1.0, abs(upper))
    cols = np.flatnonzero((rc > upper - z + margin) & (x <= 1e-9))
    cols = cols[cols >= 1].astype(np.int32)
    if cols.size:
        mdl.h.changeColsBounds(cols.size, cols, np.zeros(cols.size), np.zeros(cols.size))
    return int(cols.size)


def _lp_cuts(mdl: _Model, y: np.ndarray, x: np.ndarray, rows: Rows) -> None:
    """Exact separation of the subtour cuts at a fractional point (a Gomory-Hu tree per UAV)."""
    import networkx as nx

    for m in range(mdl.M):
        nodes = np.flatnonzero(y[:, m] > _EPS)
        if len(nodes) < 2:
            continue
        G = nx.Graph()
        G.add_nodes_from(nodes.tolist())
        for e in np.flatnonzero(x[:, m] > _EPS):
            G.add_edge(int(mdl.I[e]), int(mdl.J[e]), capacity=float(x[e, m]))
        comps = [np.array(sorted(c)) for c in nx.connected_components(G)]
        sides = comps if len(comps) > 1 else []
        if len(comps) == 1:
            tree = nx.gomory_hu_tree(G)
            for u, w, data in list(tree.edges(data=True)):
                tree.remove_edge(u, w)
                side = np.array(sorted(nx.node_connected_component(tree, u)))
                tree.add_edge(u, w, **data)
                sides.append(side)
        for S in sides:
            rest = np.setdiff1d(nodes, S)
            if rest.size == 0:
                continue
            s = int(S[np.argmax(y[S, m])])
            t = int(rest[np.argmax(y[rest, m])])
            inside = np.zeros(mdl.n_items, dtype=bool)
            inside[S] = True
            if float(x[inside[mdl.I] != inside[mdl.J], m].sum()) < 2 * (y[s, m] + y[t, m] - 1) - 1e-4:
                mdl.cut(rows, m, S, s, t)


def solve_tours(D: np.ndarray, hover: np.ndarray, num_uavs: int, *, fixed: list[int] | None = None,
                aggregates: tuple[Aggregate, ...] = (), time_limit: float | None = None,
                threads: int | None = None, xy: np.ndarray | None = None) -> ToursResult:
    """Solve the model of the module docstring.

    ``D`` (``(n, n)``, seconds) lower-bounds the flight time between CPs; ``hover``
    (``(n,)``, seconds) is each CP's collection time; ``fixed[t]`` is the UAV that
    must collect ``t`` (``-1``: free); ``xy`` (CP positions relative to the BS)
    only shapes the starting partition.
    ``time_limit`` bounds the whole solve; the best bound proven by then is returned.
    """
    import highspy

    dl = Deadline(time_limit)
    n, M = len(hover), num_uavs
    D = np.asarray(D, float)
    hover = np.asarray(hover, float)
    if n == 0:
        return ToursResult(0.0, 0.0, (), True, "empty", 0, 0, dl.elapsed())
    if fixed is not None and len(fixed) != n:
        raise ValueError("fixed must give one UAV (or -1) per item")
    mdl = _Model(D, hover, M, None if fixed is None else list(fixed), tuple(aggregates), threads, xy)
    h = mdl.h
    optimal = highspy.HighsModelStatus.kOptimal
    bound, upper, best = 0.0, math.inf, None
    rounds = cuts = 0
    notes: list[str] = []

    def offer(y: np.ndarray) -> None:
        """The exact tours of an integral assignment: a feasible point of the full model."""
        nonlocal upper, best
        labels = [m for m in range(M) if y[:, m].any()]
        groups = [list(np.flatnonzero(y[:, m])) for m in labels]
        tours = [_tour(D, g, dl) for g in groups]
        val = mdl.value_of(groups, tours)
        if val < upper - 1e-9:
            upper, best = val, (groups, tours, labels)

    def run(integral: bool) -> bool:
        if dl.over():
            return False
        h.changeColsIntegrality(mdl.int_cols.size, mdl.int_cols,
                                np.full(mdl.int_cols.size, 1 if integral else 0, dtype=np.uint8))
        left = dl.left()
        h.setOptionValue("time_limit", float(left) if np.isfinite(left) else 1e30)
        if integral:
            h.setOptionValue("mip_rel_gap", 0.0)
            h.setOptionValue("mip_abs_gap", 1e-7)
            h.setOptionValue("mip_improving_solution_save", True)
            if best is not None:
                sol = highspy.HighsSolution()
                sol.col_value = list(mdl.point(best[0], best[1], upper, best[2]))
                sol.value_valid = True
                h.setSolution(sol)
        highs_threads(threads)  # an exact TSP solve in between may have restarted HiGHS's scheduler
        h.run()
        return True

    if mdl.free:
        _local_search(mdl, _Offer(mdl, D, dl, offer), dl)
    else:
        offer(np.array([[1 if m == f else 0 for m in range(M)] for f in fixed], dtype=int))
    fixed_cols = 0
    while run(False) and h.getModelStatus() == optimal:  # LP rounds at the root
        z = h.getInfo().objective_function_value
        bound = max(bound, z)
        sol = h.getSolution()
        y, x = mdl.split(np.asarray(sol.col_value))
        rows = Rows()
        _lp_cuts(mdl, y, x, rows)
        rounds += 1
        if not len(rows):
            fixed_cols = _fix_by_reduced_cost(mdl, np.asarray(sol.col_value), np.asarray(sol.col_dual), z, upper)
            break
        cuts += rows.flush(h)
    if rounds == 0:
        notes.append(f"root LP not solved: {h.modelStatusToString(h.getModelStatus())}")
    notes.append(f"root LP bound {bound:.3f} after {rounds} rounds and {cuts} cuts ({dl.elapsed():.1f} s); "
                 f"{fixed_cols} columns fixed at 0 by reduced cost against {upper:.3f}")
    status, proven = "lp", False
    while run(True):
        st, info = h.getModelStatus(), h.getInfo()
        if np.isfinite(info.mip_dual_bound):
            bound = max(bound, float(info.mip_dual_bound))
        status = h.modelStatusToString(st)
        if info.primal_solution_status != 2:
            break
        sols = [np.asarray(h.getSolution().col_value)]
        sols += [np.asarray(s.col_value) for s in h.getSavedMipSolutions()]
        rows = Rows()
        final_clean = True
        for q, sol in enumerate(sols):
            y, x = mdl.split(sol)
            yi, xi = np.round(y).astype(int), np.round(x).astype(int)
            clean = True
            for m in range(M):
                g = list(np.flatnonzero(yi[:, m]))
                if len(g) < 3:
                    continue
                es = [(int(mdl.I[e]), int(mdl.J[e])) for e in np.flatnonzero(xi[:, m] > 0)]
                comps = _components(g, es)
                if len(comps) > 1:
                    clean = False
                    for S in comps:
                        rest = [k for k in g if k not in set(S.tolist())]
                        mdl.cut(rows, m, S, int(S[0]), int(rest[0]))
            if q == 0:
                final_clean = clean
                offer(yi)
        if st == optimal:
            bound = max(bound, float(info.objective_function_value))
            if final_clean:
                proven = True
                break
        if not len(rows) or st != optimal:
            break
        cuts += rows.flush(h)
        rounds += 1
        notes.append(f"MILP round: {status}, bound {bound:.3f}, {cuts} cuts, {dl.elapsed():.1f} s")
    if np.isfinite(upper):
        bound = min(bound, upper)
    opt = proven or (np.isfinite(upper) and upper - bound <= 1e-6 * max(1.0, upper))
    groups = tuple(tuple(int(k) for k in g) for g in best[0]) if best else ()
    return ToursResult(float(bound), None if not np.isfinite(upper) else float(upper), groups, bool(opt),
                       status, rounds, cuts, dl.elapsed(), tuple(notes))
