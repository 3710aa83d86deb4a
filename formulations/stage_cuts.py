r"""Valid inequalities of the stage MILP, and the instance-level bounds behind them.

Every function named ``*_cut(s)`` adds to a built :class:`formulations.stage_milp.StageModel`
an inequality that every plan of the *exact* stage model satisfies (each
docstring says why), so the lower variant stays a relaxation; the functions
they rest on (:func:`stage_groups`, :func:`hover_conflict_bound`,
:func:`subset_tours`, :func:`joint_partition_bounds`, :func:`relay_cannot_join`)
work on the instance alone.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pyomo.environ as pyo

from seamless.instance import Instance

if TYPE_CHECKING:
    from formulations.stage_milp import StageModel

__all__ = ["add_valid_cuts", "hover_sync_groups", "hover_sync_cut", "segment_flight_cuts", "relay_cannot_join",
           "relay_conflict_cuts", "stage_groups", "hover_conflict_bound", "hover_conflict_cut", "subset_tours",
           "joint_partition_bounds", "joint_partition_cuts"]


def add_valid_cuts(sm: StageModel) -> None:
    r"""Valid inequalities: true of every plan of the exact stage model.

    - :math:`\sum_s \tau_s \ge \sum_{k \in C_m} T_k` (region) and
      :math:`\ge \max_k T_k`, :math:`\ge \sum_k T_k / M` (both): a UAV collects
      one CP per stage, and at most ``M`` CPs share one.
    - :math:`\sum_s f_s \ge TSP_m / v_{max}` (region): UAV *m*'s closed path
      passes all its CPs, so it is no shorter than the shortest tour, and each
      :math:`f_s` covers *m*'s flight. ``TSP_m`` must be a proven bound.
    - :math:`T \ge T_{low}` (region), eq. (28), the sum of the two.
    These hold for the exact model, so adding them to the lower variant keeps
    it a relaxation of the exact model.
    """
    m_, inst, o = sm.model, sm.instance, sm.options
    if inst.num_cps == 0:
        return
    hov = inst.hover
    total_tau = sum(m_.tau[s] for s in m_.S)
    total_f = sum(m_.f[s] for s in m_.S)
    m_.cut_hover_max = pyo.Constraint(expr=total_tau >= float(hov.max()))
    m_.cut_hover_share = pyo.Constraint(expr=total_tau >= float(hov.sum()) / inst.num_uavs)
    if o.assignment == "region":
        per = [float(hov[inst.cps_of(m)].sum()) for m in range(inst.num_uavs)]
        m_.cut_hover_uav = pyo.Constraint(m_.U, rule=lambda _, m: total_tau >= per[m])
        if o.tour_bounds is not None:
            tb = o.tour_bounds
            m_.cut_tour_uav = pyo.Constraint(m_.U, rule=lambda _, m: total_f >= float(tb[m]) / inst.v_max)
        if o.t_low is not None:
            m_.cut_t_low = pyo.Constraint(expr=total_tau + total_f >= float(o.t_low))


def hover_sync_groups(instance: Instance, assignment: str) -> float:
    r"""The least total hover of any stage plan: the sorted-matching bound.

    A stage serves at most one CP per UAV, each CP is served in one stage, and
    :math:`\tau_s \ge` the longest hover it serves (eqs. 23-25). So
    :math:`\sum_s \tau_s \ge \min` over groupings of the CPs into stages (each
    group at most one CP of every owner in region mode; at most ``M`` CPs in
    joint mode) of the sum of the groups' largest hovers. That minimum is
    reached by grouping by rank: region mode, sort every UAV's hovers
    descending and group the ``i``-th largest of every UAV (sum over ``i`` of
    the largest ``i``-th); joint mode, sort all hovers descending and cut into
    blocks of ``M`` (sum of every ``M``-th, from the largest). Proof by exchange:
    the group holding the overall largest hover ``x`` costs ``x`` whatever else
    it holds, so moving the largest remaining hover of every other UAV (joint:
    the ``M - 1`` next largest) into it and their former occupants out costs
    nothing there and cannot raise the groups they leave (each is replaced by
    something no longer); recurse on the rest.
    """
    hov = np.asarray(instance.hover, float)
    if hov.size == 0:
        return 0.0
    if assignment == "joint":
        return float(np.sort(hov)[::-1][:: instance.num_uavs].sum())
    lists = [np.sort(hov[instance.cps_of(m)])[::-1] for m in range(instance.num_uavs)]
    n = max(len(x) for x in lists)
    return float(sum(max(float(x[i]) if i < len(x) else 0.0 for x in lists) for i in range(n)))


def hover_sync_cut(sm: StageModel) -> None:
    r""":math:`\sum_s \tau_s \ge H_{sync}` (:func:`hover_sync_groups`).

    Valid for every plan of the exact stage model (eqs. 23-25 and "one CP per
    UAV per stage"), hence for both variants. It dominates the hover cuts of
    :func:`add_valid_cuts`, and with the tour cuts it gives
    :math:`T \ge H_{sync} + \max_m TSP_m / v_{max} \ge T_{low}` (region).
    """
    m_ = sm.model
    h = hover_sync_groups(sm.instance, sm.options.assignment)
    m_.cut_hover_sync = pyo.Constraint(expr=sum(m_.tau[s] for s in m_.S) >= h)


def segment_flight_cuts(sm: StageModel) -> None:
    r"""A UAV's flight between two consecutive collections (eqs. 21-22 and the triangle inequality).

    For UAV *m*, CPs :math:`k \ne k'` it may serve, a slot *s* and a window of
    :math:`g \le w` transitions (:math:`s' = s + g`, cyclic):

    .. math::

        \sum_{t=s}^{s+g-1} f_t \ \ge\ \frac{\|p_k - p_{k'}\|}{v_{max}}
        \Big(y_{mks} + y_{mk's'} - 1 - \sum_{t=s+1}^{s+g-1} \sum_{k''} y_{mk''t}\Big).

    If *m* serves *k* at *s*, *k'* at *s'* and nothing in between, the bracket
    is 1: *m* sits at :math:`p_k` at the end of stage *s* and at :math:`p_{k'}`
    at stage *s'* (every UAV stays put during a stage, eq. 25), so its flights
    over transitions :math:`s..s'-1` add up to at least :math:`\|p_k - p_{k'}\|`
    (triangle inequality), and each is at most :math:`v_{max} f_t`. Otherwise
    the bracket is at most 0 and the row is void (:math:`f \ge 0`). It uses the
    exact distance, so it is valid for the exact model; added to the lower
    variant (a relaxation) it keeps it a relaxation, and the upper variant's
    plans satisfy it as exact-norm plans do. With ``g = 1`` it is the
    adjacent-service cut :math:`f_s \ge d_{kk'}/v_{max}\,(y_{mks} + y_{mk',s+1} - 1)`.
    """
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    w = min(sm.options.segment_cuts, S - 1)
    if w < 1:
        return
    xy = inst.cp_xy
    ks = {m: [k for (mm, k) in m_.Y if mm == m] for m in m_.U}
    rows = []
    for m in m_.U:
        for k in ks[m]:
            for k2 in ks[m]:
                if k2 == k:
                    continue
                d = float(np.hypot(*(xy[k] - xy[k2]))) / inst.v_max
                if d <= 0:
                    continue
                for s in range(S):
                    for g in range(1, w + 1):
                        rows.append((m, k, k2, s, g, d))
    if not rows:
        return

    def rule(_, n):
        m, k, k2, s, g, d = rows[n]
        window = sum(m_.f[(s + t) % S] for t in range(g))
        between = sum(m_.y[m, kk, (s + t) % S] for t in range(1, g) for kk in ks[m])
        return window >= d * (m_.y[m, k, s] + m_.y[m, k2, (s + g) % S] - 1 - between)

    m_.cut_segment = pyo.Constraint(range(len(rows)), rule=rule)


def _disks_meet(centres: list[np.ndarray], radii: list[float], tol: float) -> bool:
    """Whether some point lies within every disk (each radius widened by ``tol``).

    If the intersection of disks is not empty, its boundary has a vertex (a
    point where two circles cross, inside every disk) or is one whole circle
    (a disk inside all the others, whose centre then lies in all). So testing
    the centres and the pairwise crossing points decides it.
    """
    r = [x + tol for x in radii]
    cands = list(centres)
    for a in range(len(centres)):
        for b in range(a + 1, len(centres)):
            ca, cb = centres[a], centres[b]
            d = float(np.hypot(*(cb - ca)))
            if d > r[a] + r[b]:
                return False
            if d < 1e-12:
                continue
            u = (cb - ca) / d
            x = (d * d + r[a] ** 2 - r[b] ** 2) / (2 * d)
            h = math.sqrt(max(r[a] ** 2 - x * x, 0.0))
            n = np.array([-u[1], u[0]])
            cands += [ca + u * x + n * h, ca + u * x - n * h, ca + u * min(r[a], d)]
    return any(all(float(np.hypot(*(p - c))) <= rr + tol for c, rr in zip(centres, r)) for p in cands)


def relay_cannot_join(instance: Instance, points: list[np.ndarray], free: int, tol: float = 1.0) -> bool | None:
    """``True`` if no placement of ``free`` more UAVs (anywhere in the plane) connects the BS and
    UAVs at ``points`` by edges within range; ``False`` if one does; ``None`` if not decided
    (more than one free UAV needed to join three or more components)."""
    bs = np.asarray(instance.bs, float)
    nodes = [bs] + [np.asarray(p, float) for p in points]
    rng = lambda i, j: instance.r_u2b if 0 in (i, j) else instance.r_u2u  # noqa: E731
    par = list(range(len(nodes)))

    def root(i):
        while par[i] != i:
            i = par[i]
        return i

    for i in range(len(nodes)):
        for j in range(i + 1, len(nodes)):
            if float(np.hypot(*(nodes[i] - nodes[j]))) <= rng(i, j) + tol:
                par[root(i)] = root(j)
    comps: dict[int, list[int]] = {}
    for i in range(len(nodes)):
        comps.setdefault(root(i), []).append(i)
    if len(comps) == 1:
        return False
    if free == 0:
        return True
    if free > 1:
        return None
    # one free UAV must be in range of some node of every component (UAV range r_u2u, BS range r_u2b)
    import itertools

    for pick in itertools.product(*comps.values()):
        if _disks_meet([nodes[i] for i in pick], [instance.r_u2b if i == 0 else instance.r_u2u for i in pick], tol):
            return False
    return True


def relay_conflict_cuts(sm: StageModel) -> None:
    r"""Two CPs that no stage can serve together (eqs. 11-13 at the stage, exact norms).

    If UAVs sit at :math:`p_k` and :math:`p_{k'}` and no placement of the other
    :math:`M - 2` UAVs *anywhere in the plane* gives a graph of in-range edges
    (``r_u2b`` to the BS, ``r_u2u`` between UAVs) connecting the BS and every UAV
    (:func:`relay_cannot_join`, decided exactly for :math:`M - 2 \le 1` free UAVs;
    pairs it cannot decide get no row), then no stage of the exact model serves
    both: the transition leaving that stage needs a tree in range at that stage.
    Serving UAVs are pinned and any other UAV is only more constrained than
    "anywhere", so the row is valid. Two CPs served in one stage are served by
    two different UAVs (one CP per UAV per stage), so the row aggregates over
    UAVs: :math:`\sum_m y_{mks} + \sum_m y_{mk's} \le 1` for every stage. A
    tolerance of 1 m counts near misses as compatible (fewer rows, still valid).
    In region mode only pairs with different owners are checked (same owner
    cannot share a stage anyway).
    """
    m_, inst = sm.model, sm.instance
    M, K, xy = inst.num_uavs, inst.num_cps, inst.cp_xy
    if M < 2:
        return
    ms = {k: [m for (m, kk) in m_.Y if kk == k] for k in range(K)}
    pairs = []
    for k in range(K):
        for k2 in range(k + 1, K):
            if sm.options.assignment == "region" and inst.cps[k].uav == inst.cps[k2].uav:
                continue
            if relay_cannot_join(inst, [xy[k], xy[k2]], M - 2) is True:
                pairs.append((k, k2))
    sm.notes.append(f"{len(pairs)} relay conflict pairs")
    if not pairs:
        return
    m_.cut_conflict = pyo.Constraint(
        range(len(pairs)), m_.S,
        rule=lambda _, n, s: sum(m_.y[m, pairs[n][0], s] for m in ms[pairs[n][0]])
        + sum(m_.y[m, pairs[n][1], s] for m in ms[pairs[n][1]]) <= 1,
    )


def stage_groups(instance: Instance, assignment: str) -> list[tuple[int, ...]]:
    """Every set of CPs that one stage of the exact model may serve together.

    At most one CP per UAV (region: distinct owners; joint: at most ``M``), and not
    excluded by :func:`relay_cannot_join` with the other UAVs free (a pair or a
    larger group whose UAVs plus the free ones cannot be connected to the BS; a
    group containing such a pair neither). Groups it cannot decide are kept.
    """
    import itertools

    K, M, xy = instance.num_cps, instance.num_uavs, instance.cp_xy
    own = [cp.uav for cp in instance.cps]
    bad_pair = set()
    out: list[tuple[int, ...]] = []
    for size in range(1, min(M, K) + 1):
        for g in itertools.combinations(range(K), size):
            if assignment == "region" and len({own[k] for k in g}) < size:
                continue
            if size >= 3 and any(p in bad_pair for p in itertools.combinations(g, 2)):
                continue
            if size >= 2 and relay_cannot_join(instance, [xy[k] for k in g], M - size) is True:
                if size == 2:
                    bad_pair.add(g)
                continue
            out.append(g)
    return out


def hover_conflict_bound(instance: Instance, assignment: str) -> float:
    r"""The least total hover of any plan, stages grouped as the backhaul allows.

    Every stage plan of the exact model partitions the CPs into the sets its
    stages serve, each set one of :func:`stage_groups`, and
    :math:`\sum_s \tau_s \ge \sum_{\text{stages}} \max` hover of the set
    (eqs. 23-25). So the optimum of the set-partitioning problem
    :math:`\min \sum_g c_g x_g`, :math:`\sum_{g \ni k} x_g = 1`, :math:`x \in \{0,1\}`,
    :math:`c_g = \max_{k \in g} T_k`, bounds the total hover from below. It is
    solved by HiGHS (``scipy.optimize.milp``) with zero gap, and its *dual bound*
    is returned (the optimum when proven); if it fails, the sorted-matching bound
    :func:`hover_sync_groups`, which ignores the backhaul, is returned instead.
    Always at least that bound when solved (fewer groups than it allows).
    """
    from scipy.optimize import Bounds, LinearConstraint, milp

    K = instance.num_cps
    if K == 0:
        return 0.0
    groups = stage_groups(instance, assignment)
    A = np.zeros((K, len(groups)))
    for j, g in enumerate(groups):
        A[list(g), j] = 1.0
    c = np.array([max(float(instance.hover[k]) for k in g) for g in groups])
    res = milp(c, constraints=LinearConstraint(A, 1, 1), integrality=np.ones(len(groups)), bounds=Bounds(0, 1),
               options={"mip_rel_gap": 0.0, "time_limit": 60.0})
    fallback = hover_sync_groups(instance, assignment)
    bound = getattr(res, "mip_dual_bound", None)
    if res.status == 0 and bound is not None and np.isfinite(bound):
        return float(max(min(bound, res.fun), fallback))
    return fallback


def hover_conflict_cut(sm: StageModel) -> None:
    r""":math:`\sum_s \tau_s \ge H_{conf}` (:func:`hover_conflict_bound`).

    Valid for every plan of the exact model, hence for both variants (the
    ranges behind it are exact, like the tour bounds behind ``T_low``). With the
    tour cuts, :math:`T \ge H_{conf} + \max_m TSP_m / v_{max}` (region).
    """
    m_ = sm.model
    h = hover_conflict_bound(sm.instance, sm.options.assignment)
    sm.notes.append(f"hover bound with relay conflicts {h:.3f} s")
    m_.cut_hover_conflict = pyo.Constraint(expr=sum(m_.tau[s] for s in m_.S) >= h)


def subset_tours(xy: np.ndarray) -> np.ndarray:
    """The shortest closed tour through every subset of the points (bit mask), by Held-Karp.

    ``out[mask]`` is exact (dynamic programming over subsets, start at the lowest
    member); 0 for one point or none. ``O(2^K K^2)``.
    """
    K = len(xy)
    D = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    N = 1 << K
    dp = np.full((N, K), np.inf)
    out = np.zeros(N)
    for k in range(K):
        dp[1 << k, k] = 0.0
    for mask in range(1, N):
        low = (mask & -mask).bit_length() - 1
        if mask == 1 << low:
            continue
        members = [j for j in range(K) if mask >> j & 1]
        for j in members:
            if j == low:
                continue
            prev = mask ^ (1 << j)
            dp[mask, j] = min(dp[prev, i] + D[i, j] for i in members if prev >> i & 1)
        out[mask] = min(dp[mask, j] + D[j, low] for j in members if j != low)
    return out


def joint_partition_bounds(instance: Instance) -> tuple[float, float] | None:
    r"""``(T_part, F_part)``: lower bounds on ``T`` and on total flight of any joint plan.

    A joint plan assigns every CP to the UAV that serves it; for that assignment,
    eq. (28)'s argument holds (each UAV's closed path visits its CPs and is
    flown within :math:`\sum_s f_s`; it hovers at each within :math:`\sum_s \tau_s`),
    so :math:`T \ge \max_m (TSP(G_m)/v_{max} + H(G_m))` and
    :math:`\sum_s f_s \ge \max_m TSP(G_m)/v_{max}`. Minimising each over every
    assignment (enumerated: :math:`M^{K-1}`, UAV 0 holding CP 0 by relabelling)
    bounds every joint plan. Tours are exact (:func:`subset_tours`). ``None``
    beyond ``K = 13`` (too many assignments).
    """
    import itertools

    K, M = instance.num_cps, instance.num_uavs
    if K == 0:
        return 0.0, 0.0
    if K > 13:
        return None
    tour = subset_tours(np.asarray(instance.cp_xy, float)) / instance.v_max
    hov = np.asarray(instance.hover, float)
    H = np.zeros(1 << K)
    for mask in range(1, 1 << K):
        low = (mask & -mask).bit_length() - 1
        H[mask] = H[mask ^ (1 << low)] + hov[low]
    bt = bf = math.inf
    for lab in itertools.product(range(M), repeat=K - 1):
        masks = [0] * M
        masks[0] = 1
        for k, m in enumerate(lab, start=1):
            masks[m] |= 1 << k
        bt = min(bt, max(tour[x] + H[x] for x in masks))
        bf = min(bf, max(tour[x] for x in masks))
    return float(bt), float(bf)


def joint_partition_cuts(sm: StageModel) -> None:
    r"""Joint mode: :math:`T \ge T_{part}` and :math:`\sum_s f_s \ge F_{part}` (:func:`joint_partition_bounds`).

    Both hold for every plan of the exact model (the tours are Euclidean), so
    adding them keeps the lower variant a relaxation of it.
    """
    m_ = sm.model
    if sm.options.assignment != "joint":
        return
    b = joint_partition_bounds(sm.instance)
    if b is None:
        sm.notes.append("joint partition bounds skipped: K > 13")
        return
    sm.notes.append(f"joint partition bounds T >= {b[0]:.3f}, flight >= {b[1]:.3f} s")
    total_f = sum(m_.f[s] for s in m_.S)
    m_.cut_joint_t = pyo.Constraint(expr=sum(m_.tau[s] for s in m_.S) + total_f >= b[0])
    m_.cut_joint_f = pyo.Constraint(expr=total_f >= b[1])
