r"""Collection bounds: how long the CPs take to collect when only connectable sets may be collected at once.

``collection-lp`` (P1, asynchronous collections; the fractional analogue of ``H_conf``)
    At an instant ``t`` let ``G(t)`` be the set of CPs being collected. Its
    collectors sit within ``POS_TOL`` of its CPs, one UAV per CP (a UAV collects
    one CP at a time, eqs. 8 and 10), and with the other ``M - |G|`` UAVs as
    relays they keep a backhaul tree at ``t`` (eqs. 11-13 hold at every
    instant). So ``G(t)`` is one of the *collectable sets*
    :func:`formulations.stage_cuts.stage_groups` returns: every set of at most
    ``M`` CPs (region mode: distinct owners) except those *proven* impossible to
    connect with the other UAVs anywhere in the plane (ranges widened by 1 m,
    far more than the verifier's 1e-3 m; sets it cannot decide are kept). With
    ``x_G`` the measure of ``{t : G(t) = G}``, every CP is collected for at least
    its hover and the ``x_G`` are disjoint times within ``[0, T]``:

    .. math::

        T \ \ge\ \min \sum_G x_G \quad\text{s.t.}\quad \sum_{G \ni k} x_G \ge T_k\ \forall k,\quad x \ge 0.

    The LP is solved by HiGHS and its value is taken from a *dual* solution made
    exactly feasible: any ``pi >= 0`` with ``sum_{k in G} pi_k <= 1`` for every
    collectable ``G`` proves ``T >= sum_k T_k pi_k`` (weak duality), so the
    solver's duals are clipped at 0 and scaled down until every row holds in
    exact arithmetic. Valid for P1 and so for P2 (``joint`` groups: all four
    problems; ``region`` groups: the region problems).

``hover-conflict`` (P2, the stage model)
    The same sets, but a stage collects its set *together* for the longest of its
    hovers: the integer set partitioning of
    :func:`formulations.stage_cuts.hover_conflict_bound` (its proven optimum or
    dual bound). Valid for the stage problems of its assignment only.
"""

from __future__ import annotations

import time

import numpy as np

from formulations.bounds.common import Part, hovers, new_highs
from seamless.highs import highs_threads
from seamless.instance import Instance

__all__ = ["collection_lp_bound", "collection_lp", "hover_conflict_part"]


def collection_lp(instance: Instance, assignment: str, *, groups: list[tuple[int, ...]] | None = None,
                  threads: int | None = None, time_limit: float | None = None) -> tuple[float, bool]:
    """``(value, optimal)`` of the collection LP (module docstring); ``value`` is proven by a dual solution."""
    import highspy

    from formulations.stage_cuts import stage_groups

    K = instance.num_cps
    h = hovers(instance)
    if K == 0:
        return 0.0, True
    G = stage_groups(instance, assignment) if groups is None else list(groups)
    n = len(G)
    hs = new_highs(threads, time_limit)
    e0 = np.zeros(0, np.int32)
    hs.addCols(n, np.ones(n), np.zeros(n), np.full(n, np.inf), 0, e0, e0, np.zeros(0))
    members: list[list[int]] = [[] for _ in range(K)]
    for j, g in enumerate(G):
        for k in g:
            members[k].append(j)
    starts = np.cumsum([0] + [len(m) for m in members[:-1]]).astype(np.int32)
    idx = np.concatenate([np.array(m, dtype=np.int32) for m in members]) if n else np.zeros(0, np.int32)
    hs.addRows(K, h, np.full(K, np.inf), idx.size, starts, idx, np.ones(idx.size))
    highs_threads(threads)
    hs.run()
    optimal = hs.getModelStatus() == highspy.HighsModelStatus.kOptimal
    pi = np.maximum(np.asarray(hs.getSolution().row_dual, float), 0.0) if optimal else np.zeros(K)
    if not optimal or not np.isfinite(pi).all():
        pi = np.zeros(K)
    worst = max((float(pi[list(g)].sum()) for g in G), default=0.0)
    if worst > 1.0:
        pi = pi / worst
    value = float(np.dot(h, pi))
    # the single-CP sets are always collectable, so T >= max_k T_k holds whatever the LP did
    return max(value, float(h.max())), optimal


def collection_lp_bound(instance: Instance, *, assignment: str = "joint", threads: int | None = None,
                        time_limit: float | None = None) -> Part:
    """The collection LP as an ingredient (module docstring)."""
    t0 = time.perf_counter()
    value, optimal = collection_lp(instance, assignment, threads=threads, time_limit=time_limit)
    valid = ("p1-joint", "p1-region", "p2-joint", "p2-region") if assignment == "joint" else ("p1-region", "p2-region")
    return Part(f"collection-lp-{assignment}", value, True, time.perf_counter() - t0, valid, optimal,
                "LP solved to optimality" if optimal else "LP not solved: the bound is max hover")


def hover_conflict_part(instance: Instance, *, assignment: str = "region") -> Part:
    """``H_conf`` (module docstring) as an ingredient: a bound on P2's total stage hover, hence on ``T``."""
    from formulations.stage_cuts import hover_conflict_bound

    t0 = time.perf_counter()
    value = hover_conflict_bound(instance, assignment)
    valid = ("p2-joint", "p2-region") if assignment == "joint" else ("p2-region",)
    return Part(f"hover-conflict-{assignment}", float(value), True, time.perf_counter() - t0, valid, False,
                "set partitioning over collectable groups (HiGHS, 60 s), or the sorted-matching bound")
