"""The ILP route of the exact TSP solver: the symmetric edge formulation with subtour cuts on HiGHS.

:func:`heuristics.tsp.solve_tsp` calls :func:`_solve_ilp` for instances too large
for Held-Karp; this module holds the cycle model, the separation of subtour cuts
(Stoer-Wagner minimum cuts) and the HiGHS loop. Its results are certified as
:mod:`heuristics.tsp` describes.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from heuristics.tsp import _Problem, _TOL, _MIP_ABS_GAP, _canonical, path_length, _nearest_neighbour, _local_search

if TYPE_CHECKING:
    import highspy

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
    """A silent ``highspy.Highs`` with HiGHS's default thread count (reset if a formulation asked for another)."""
    from seamless.highs import highs_threads, quiet_highs

    highs_threads(None)
    return quiet_highs()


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
