r"""The stage MILP of problem P2 (docs/model.md section 8), in Pyomo.

Sets: UAVs :math:`m \in \mathcal U = \{0..M-1\}`, nodes :math:`i \in \{0..M\}`
(0 is the BS, :math:`m+1` is UAV :math:`m`), stage slots
:math:`s \in \{0..S-1\}` (cyclic, :math:`s+1` taken mod :math:`S`), CPs
:math:`k`, node pairs :math:`e = (i, j)`, directions
:math:`u_l = (\cos 2\pi l/J, \sin 2\pi l/J)`.

Variables: :math:`y_{mks} \in \{0,1\}` (UAV *m* collects CP *k* during stage
*s*; only the owner under ``"region"``), positions :math:`q_{ms} \in B` (a box),
stage hover :math:`\tau_s \ge 0`, flight :math:`f_s \ge 0`, edge switches
:math:`a_{es} \in \{0,1\}` and backhaul flows :math:`g`.

.. math::

    \min\ T = \sum_s \tau_s + \sum_s f_s

    \sum_{m,s} y_{mks} = 1 \quad \forall k                       \qquad \text{(eqs. 7, 9)}

    \sum_k y_{mks} \le 1 \quad \forall m, s                      \qquad \text{(one CP at a time)}

    q_{ms} = \sum_k p_k y_{mks} + w_{ms},\ (1 - \textstyle\sum_k y_{mks})\, lo \le w_{ms} \le (1 - \textstyle\sum_k y_{mks})\, hi
                                                                  \qquad \text{(P2's } \epsilon\text{-}\phi \text{ constraint)}

    \tau_s \ge \sum_k T_k y_{mks} \quad \forall m, s              \qquad \text{(eqs. 23-25)}

    u_l \cdot (q_{m,s+1} - q_{ms}) \le c\, v_{max} f_s \quad \forall m, s, l   \qquad \text{(eqs. 21-22)}

    u_l \cdot (q_{it} - q_{jt}) \le c\, r_e + \bar M_{el} (1 - a_{es}),\ t \in \{s, s+1\}   \qquad \text{(eqs. 11, 19-20; Prop. 1)}

    \text{flow from the BS to every UAV on edges with } a_{es} = 1  \qquad \text{(eqs. 12-13: one tree per transition)}

with :math:`c = 1` in the *lower* variant (every norm by the circumscribed
J-gon: a relaxation) and :math:`c = \cos(\pi/J)` in the *upper* variant (the
inscribed J-gon: a restriction whose plans keep every range and the speed limit
with exact norms).

Options: the assignment, the number of slots, motion-only stages allowed or
not (not: exactly eq. 24), single- or multi-commodity flows, ``d_safe`` at stage
positions as disjunctions, and the valid inequalities of :func:`add_valid_cuts`.
Every constraint family is one function below, named for what it enforces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pyomo.environ as pyo

from formulations.options import VARIANTS, StageMilpOptions
from formulations.stage_cuts import (add_valid_cuts, hover_conflict_cut, hover_sync_cut, joint_partition_cuts,
                                     relay_conflict_cuts, segment_flight_cuts)
from seamless.instance import Instance
from seamless.method import option

__all__ = ["MilpOptions", "StageModel", "build_stage_milp"]


@dataclass(frozen=True)
class MilpOptions(StageMilpOptions):
    """How one variant of the stage MILP is built: the solve's options plus what the solve derives.

    The options themselves (assignment, slots, polygon, flow, ``d_safe``,
    motion-only stages, cuts, symmetry, big-M, the extra cuts) are
    :class:`formulations.options.StageMilpOptions`'s, each documented there.

    Attributes
    ----------
    variant
        ``"lower"`` (circumscribed polygons, a relaxation) or ``"upper"``
        (inscribed polygons, a restriction).
    t_low
        A certified ``T_low`` (region mode) to add as a cut, or ``None``.
    tour_bounds
        Proven lower bounds on every UAV's closed tour through its CPs
        (region mode), for the per-UAV flight cuts, or ``None``.
    """

    variant: str = option("lower", "polygon variant", choices=VARIANTS, cli=False, bench=False)
    t_low: float | None = option(None, "a certified T_low to add as a cut", low=0, cli=False, bench=False)
    tour_bounds: tuple[float, ...] | None = option(None, "proven lower bounds on every UAV's closed tour",
                                                   cli=False, bench=False)

    @classmethod
    def of(cls, options: StageMilpOptions, **derived) -> "MilpOptions":
        """The build options of one variant from the solve's options."""
        names = {s.name for s in cls.specs()}
        return cls(**({s.name: getattr(options, s.name) for s in options.specs() if s.name in names} | derived))

    @property
    def shrink(self) -> float:
        """``c``: 1 for the circumscribed polygon, ``cos(pi / J)`` for the inscribed one."""
        return 1.0 if self.variant == "lower" else math.cos(math.pi / self.polygon)


@dataclass
class StageModel:
    """A built model with the data needed to read a plan back from it."""

    model: pyo.ConcreteModel
    instance: Instance
    options: MilpOptions
    num_stages: int
    pairs: list[tuple[int, int, int]]  # (m, k) allowed, as (m, k, owner flag)
    edges: list[tuple[int, int]]
    box: tuple[np.ndarray, np.ndarray]
    notes: list[str] = field(default_factory=list)


def directions(J: int) -> np.ndarray:
    t = 2 * math.pi * np.arange(J) / J
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def position_box(instance: Instance, d_safe: bool) -> tuple[np.ndarray, np.ndarray]:
    """The box ``B`` every position lies in.

    Without ``d_safe`` the bounding box of the BS and the CPs loses nothing:
    projecting every position onto the convex hull of the BS and the CPs is
    non-expansive, so no range, flight or served position gets worse. With
    ``d_safe`` (projection may bring UAVs closer) the box is widened by
    ``M d_safe`` on every side, an assumption the result states.
    """
    pts = np.vstack([np.asarray(instance.bs, float)[None, :], instance.cp_xy])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if d_safe:
        pad = instance.num_uavs * instance.d_safe
        lo, hi = lo - pad, hi + pad
    return lo, hi


# ---------------------------------------------------------------------------
def add_variables(sm: StageModel) -> None:
    """Decision variables (docs/model.md section 8)."""
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    M = inst.num_uavs
    lo, hi = sm.box
    m_.U = pyo.RangeSet(0, M - 1)
    m_.S = pyo.RangeSet(0, S - 1)
    m_.C = pyo.Set(initialize=[0, 1])
    m_.Y = pyo.Set(initialize=[(m, k) for m, k, _ in sm.pairs], dimen=2)
    m_.E = pyo.Set(initialize=sm.edges, dimen=2)
    m_.y = pyo.Var(m_.Y, m_.S, domain=pyo.Binary)
    m_.q = pyo.Var(m_.U, m_.S, m_.C, bounds=lambda _, m, s, c: (float(lo[c]), float(hi[c])))
    m_.w = pyo.Var(m_.U, m_.S, m_.C)
    hmax = float(inst.hover.max()) if inst.num_cps else 0.0
    m_.tau = pyo.Var(m_.S, bounds=(0.0, hmax))
    diam = float(np.hypot(*(hi - lo)))
    m_.f = pyo.Var(m_.S, bounds=(0.0, diam / inst.v_max / sm.options.shrink))
    m_.a = pyo.Var(m_.E, m_.S, domain=pyo.Binary)


def collector_at_cp(sm: StageModel) -> None:
    r"""A UAV that collects CP *k* is at :math:`p_k` (P2's :math:`\epsilon`-:math:`\phi` constraint).

    Written as the convex hull of the disjunction "at one of its CPs, or
    anywhere in the box": :math:`q = \sum_k p_k y_k + w` with
    :math:`w \in (1 - \sum_k y_k) B`. Exact when ``y`` is integral and as tight
    as a big-M form can be in the relaxation.
    """
    m_, inst = sm.model, sm.instance
    xy = inst.cp_xy
    lo, hi = sm.box
    ks = {m: [k for (mm, k) in m_.Y if mm == m] for m in m_.U}

    def served(m, s):
        return sum(m_.y[m, k, s] for k in ks[m])

    if sm.options.big_m == "naive":
        _collector_at_cp_naive(sm, ks)
        return
    m_.at_cp = pyo.Constraint(
        m_.U, m_.S, m_.C,
        rule=lambda _, m, s, c: m_.q[m, s, c] == sum(float(xy[k, c]) * m_.y[m, k, s] for k in ks[m]) + m_.w[m, s, c],
    )
    m_.w_lo = pyo.Constraint(m_.U, m_.S, m_.C, rule=lambda _, m, s, c: m_.w[m, s, c] >= float(lo[c]) * (1 - served(m, s)))
    m_.w_hi = pyo.Constraint(m_.U, m_.S, m_.C, rule=lambda _, m, s, c: m_.w[m, s, c] <= float(hi[c]) * (1 - served(m, s)))


def _collector_at_cp_naive(sm: StageModel, ks: dict[int, list[int]]) -> None:
    r"""The plain big-M form of "collecting CP *k* means being at :math:`p_k`".

    :math:`\pm (q_{msc} - p_{kc}) \le W_c (1 - y_{mks})` for every CP and
    coordinate, :math:`W_c = hi_c - lo_c` (the largest coordinate difference in
    the box, so valid when :math:`y = 0`; exact when :math:`y = 1`). ``w`` is
    fixed to 0 (unused). Weaker than the hull: a fractional ``y`` pins nothing.
    """
    m_, xy = sm.model, sm.instance.cp_xy
    lo, hi = sm.box
    rows = [(m, k, s, c, sg) for m in m_.U for k in ks[m] for s in m_.S for c in (0, 1) for sg in (1, -1)]
    m_.at_cp_naive = pyo.Constraint(
        range(len(rows)),
        rule=lambda _, n: rows[n][4] * (m_.q[rows[n][0], rows[n][2], rows[n][3]] - float(xy[rows[n][1], rows[n][3]]))
        <= float(hi[rows[n][3]] - lo[rows[n][3]]) * (1 - m_.y[rows[n][0], rows[n][1], rows[n][2]]),
    )
    for v in m_.w.values():
        v.fix(0.0)


def each_cp_served_once(sm: StageModel) -> None:
    """Every CP is collected in exactly one stage by one UAV (eqs. 7 and 9)."""
    m_ = sm.model
    ms = {k: [m for (m, kk) in m_.Y if kk == k] for k in range(sm.instance.num_cps)}
    m_.served_once = pyo.Constraint(
        range(sm.instance.num_cps), rule=lambda _, k: sum(m_.y[m, k, s] for m in ms[k] for s in m_.S) == 1
    )


def one_cp_at_a_time(sm: StageModel) -> None:
    """A UAV collects at most one CP per stage (eqs. 8, 10)."""
    m_ = sm.model
    ks = {m: [k for (mm, k) in m_.Y if mm == m] for m in m_.U}
    m_.one_at_a_time = pyo.Constraint(
        m_.U, m_.S, rule=lambda _, m, s: sum(m_.y[m, k, s] for k in ks[m]) <= 1 if ks[m] else pyo.Constraint.Skip
    )


def stage_lasts_longest_hover(sm: StageModel) -> None:
    r"""A stage lasts as long as its longest collection (eqs. 23-25, Lemma 1).

    :math:`\tau_s \ge \sum_k T_k y_{mks}` for every UAV: the sum is the hover
    of the one CP that *m* serves, so this is :math:`\tau_s \ge \max` over the
    served CPs, aggregated per UAV (tighter than one row per CP).
    """
    m_, inst = sm.model, sm.instance
    ks = {m: [k for (mm, k) in m_.Y if mm == m] for m in m_.U}
    m_.stage_hover = pyo.Constraint(
        m_.U, m_.S,
        rule=lambda _, m, s: m_.tau[s] >= sum(inst.cps[k].hover * m_.y[m, k, s] for k in ks[m])
        if ks[m] else pyo.Constraint.Skip,
    )


def flight_covers_every_uav(sm: StageModel) -> None:
    r"""All UAVs fly to the next stage together; the farthest sets :math:`f_s` (eqs. 21-22).

    :math:`u_l \cdot (q_{m,s+1} - q_{ms}) \le c\, v_{max} f_s` for every
    direction: the J-gon version of :math:`\|q_{m,s+1} - q_{ms}\| \le v_{max} f_s`.
    """
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    U = directions(sm.options.polygon)
    c = sm.options.shrink
    m_.L = pyo.RangeSet(0, len(U) - 1)

    def rule(_, m, s, l):
        t = (s + 1) % S
        return (float(U[l, 0]) * (m_.q[m, t, 0] - m_.q[m, s, 0]) + float(U[l, 1]) * (m_.q[m, t, 1] - m_.q[m, s, 1])
                <= c * inst.v_max * m_.f[s])

    m_.flight = pyo.Constraint(m_.U, m_.S, m_.L, rule=rule)


def node_coordinate(model: pyo.ConcreteModel, instance: Instance, i: int, t: int, c: int):
    """Coordinate ``c`` of node ``i`` (0 the BS, ``m + 1`` UAV ``m``) at slot or knot ``t``: a number or ``q``."""
    return float(instance.bs[c]) if i == 0 else model.q[i - 1, t, c]


def along(model: pyo.ConcreteModel, instance: Instance, u: np.ndarray, i: int, j: int, t: int):
    """``u . (q_i - q_j)`` at slot or knot ``t``, a linear expression (node 0 the BS)."""
    return sum(float(u[c]) * (node_coordinate(model, instance, i, t, c) - node_coordinate(model, instance, j, t, c))
               for c in range(2))


def range_big_m(u: np.ndarray, i: int, box: tuple[np.ndarray, np.ndarray], bs: np.ndarray) -> float:
    r"""The exact maximum of ``u . (q_i - q_j)`` over positions in the box (node ``i = 0`` the BS).

    For two UAVs :math:`\sum_c |u_c| (hi_c - lo_c)`; for the BS
    :math:`\max_{q \in B} u \cdot (q_0 - q)`. Both MILPs' range rows take it, less
    the range, as their big-M: it is attained, so no smaller constant is valid.
    """
    lo, hi = box
    if i == 0:
        return float(sum(max(u[d] * (bs[d] - lo[d]), u[d] * (bs[d] - hi[d])) for d in range(2)))
    return float(abs(u[0]) * (hi[0] - lo[0]) + abs(u[1]) * (hi[1] - lo[1]))


def edge_in_range_at_both_ends(sm: StageModel) -> None:
    r"""An edge switched on for transition *s* is in range at stage *s* and at *s+1* (Prop. 1).

    :math:`u_l \cdot (q_i - q_j) \le c\, r_e + \bar M_{el} (1 - a_{es})` at both
    ends. The big-M is the exact maximum of the left side over the box, less
    :math:`c\,r_e`: for UAV-UAV edges :math:`\sum_c |u_{lc}| (hi_c - lo_c)`, for
    BS edges :math:`\max_{q \in B} u_l \cdot (q - q_0)`. No smaller constant is
    valid, since the maximum is attained. Directions where it is not positive
    need no row.
    """
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    U = directions(sm.options.polygon)
    c = sm.options.shrink
    lo, hi = sm.box
    bs = np.asarray(inst.bs, float)
    diag = float(np.hypot(*(hi - lo)))
    naive = sm.options.big_m == "naive"
    rows = []
    for (i, j) in sm.edges:
        r = inst.range_between(i, j)
        for l in range(len(U)):
            # naive: the diagonal bounds |u . (q_i - q_j)| over the box (the BS is in it), so it is valid
            bm = diag if naive else range_big_m(U[l], i, sm.box, bs) - c * r
            if bm <= 0:
                continue  # the box keeps this side in range anyway
            for s in range(S):
                for t in (s, (s + 1) % S):
                    rows.append((i, j, l, s, t, c * r, bm))
    m_.R = pyo.RangeSet(0, len(rows) - 1) if rows else pyo.Set(initialize=[])

    def rule(_, n):
        i, j, l, s, t, rr, bm = rows[n]
        u = U[l]
        lhs = along(m_, inst, u, i, j, t)
        return lhs <= rr + bm * (1 - m_.a[(i, j), s])

    m_.in_range = pyo.Constraint(m_.R, rule=rule)


def backhaul_tree_as_flow(sm: StageModel) -> None:
    """Every transition's switched-on edges connect the UAVs to the BS (eqs. 12-13).

    ``single``: the BS sends ``M`` units, every UAV keeps one, arcs carry at
    most ``M`` where their edge is on. ``multi``: one unit from the BS to each
    UAV on its own commodity, at most 1 per arc where the edge is on; its LP
    relaxation is the tighter (every cut must carry each commodity whole).
    Either way some spanning tree of on-edges exists, which is all that
    connectivity needs; extra on-edges are harmless.
    """
    m_, inst = sm.model, sm.instance
    M = inst.num_uavs
    arcs = [(i, j) for (i, j) in sm.edges] + [(j, i) for (i, j) in sm.edges]
    m_.A = pyo.Set(initialize=arcs, dimen=2)
    edge = lambda i, j: (min(i, j), max(i, j))  # noqa: E731
    nodes = range(M + 1)
    if sm.options.flow == "single":
        m_.g = pyo.Var(m_.A, m_.S, bounds=(0.0, float(M)))
        m_.g_cap = pyo.Constraint(m_.A, m_.S, rule=lambda _, i, j, s: m_.g[i, j, s] <= M * m_.a[edge(i, j), s])

        def balance(_, n, s):
            out = sum(m_.g[i, j, s] for (i, j) in arcs if i == n)
            inn = sum(m_.g[i, j, s] for (i, j) in arcs if j == n)
            return out - inn == (M if n == 0 else -1)

        m_.g_balance = pyo.Constraint(nodes, m_.S, rule=balance)
    else:
        m_.g = pyo.Var(m_.U, m_.A, m_.S, bounds=(0.0, 1.0))
        m_.g_cap = pyo.Constraint(
            m_.U, m_.A, m_.S, rule=lambda _, o, i, j, s: m_.g[o, i, j, s] <= m_.a[edge(i, j), s]
        )

        def balance(_, o, n, s):
            out = sum(m_.g[o, i, j, s] for (i, j) in arcs if i == n)
            inn = sum(m_.g[o, i, j, s] for (i, j) in arcs if j == n)
            return out - inn == (1 if n == 0 else (-1 if n == o + 1 else 0))

        m_.g_balance = pyo.Constraint(m_.U, nodes, m_.S, rule=balance)
    m_.tree_size = pyo.Constraint(m_.S, rule=lambda _, s: sum(m_.a[e, s] for e in m_.E) >= M)


def separation_at_stages(sm: StageModel) -> None:
    r"""UAVs are ``d_safe`` apart at every stage (eq. 14, at waypoints), as disjunctions.

    :math:`\|q_m - q_{m'}\| \ge d` holds if some direction has
    :math:`u_l \cdot (q_m - q_{m'}) \ge d` (upper variant: this implies it) and
    implies that some has :math:`\ge d \cos(\pi/J)` (lower variant: the
    relaxation). One binary per direction selects it; big-M
    :math:`d + \sum_c |u_{lc}| (hi_c - lo_c)` is the exact worst case over the box.
    """
    m_, inst = sm.model, sm.instance
    U = directions(sm.options.polygon)
    d = inst.d_safe * (1.0 if sm.options.variant == "upper" else math.cos(math.pi / sm.options.polygon))
    lo, hi = sm.box
    span = hi - lo
    pairs = [(a, b) for a in range(inst.num_uavs) for b in range(a + 1, inst.num_uavs)]
    if not pairs or d <= 0:
        return
    m_.P = pyo.Set(initialize=pairs, dimen=2)
    m_.sep = pyo.Var(m_.P, m_.S, m_.L, domain=pyo.Binary)
    m_.sep_any = pyo.Constraint(m_.P, m_.S, rule=lambda _, a, b, s: sum(m_.sep[a, b, s, l] for l in m_.L) >= 1)

    def rule(_, a, b, s, l):
        u = U[l]
        bm = d + abs(u[0]) * span[0] + abs(u[1]) * span[1]
        lhs = u[0] * (m_.q[a, s, 0] - m_.q[b, s, 0]) + u[1] * (m_.q[a, s, 1] - m_.q[b, s, 1])
        return lhs >= d - bm * (1 - m_.sep[a, b, s, l])

    m_.sep_dir = pyo.Constraint(m_.P, m_.S, m_.L, rule=rule)


def slot_use(sm: StageModel) -> None:
    """Which slots are stages at all, and (eq. 24) whether a stage must serve.

    ``used_s = 0`` marks an *empty slot*: it serves nothing and leaves every UAV
    where it was (``|q_{m,s} - q_{m,s-1}| <= span used_s`` per coordinate, the
    big-M ``span`` being the box's width, the largest coordinate difference),
    so it adds no hover and no flight and is no stage at all. A slot that
    serves is used. With ``motion_only=False`` a used slot must also serve,
    which is exactly eq. (24); with ``motion_only=True`` a used slot may serve
    nothing and only move (a motion-only stage). Empty slots give the
    symmetry breaking of :func:`break_symmetry` something to order.
    """
    m_ = sm.model
    lo, hi = sm.box
    m_.used = pyo.Var(m_.S, domain=pyo.Binary)
    m_.used_if_serving = pyo.Constraint(m_.Y, m_.S, rule=lambda _, m, k, s: m_.used[s] >= m_.y[m, k, s])
    if not sm.options.motion_only:
        m_.serving_if_used = pyo.Constraint(
            m_.S, rule=lambda _, s: m_.used[s] <= sum(m_.y[m, k, s] for (m, k) in m_.Y)
        )
    S = sm.num_stages

    def still(_, m, s, c, sign):
        prev = (s - 1) % S
        diff = m_.q[m, s, c] - m_.q[m, prev, c]
        return sign * diff <= float(hi[c] - lo[c]) * m_.used[s]

    m_.Sign = pyo.Set(initialize=[1, -1])
    m_.unused_still = pyo.Constraint(m_.U, m_.S, m_.C, m_.Sign, rule=still)


def break_symmetry(sm: StageModel) -> None:
    """Valid symmetry breaking; each piece keeps at least one optimal plan.

    - *Rotation*: a stage plan is a cycle, and rotating it changes nothing
      (``T`` is a sum over the cycle), so the stage serving CP 0 may be slot 0.
    - *Empty slots last*: an empty slot (:func:`slot_use`) repeats the
      previous positions, so deleting it and appending a copy of the last
      slot at the end changes no flight (the closing flight is unchanged);
      used slots can come first. Compatible with the rotation (rotate first,
      then move the empty slots behind).
    - *UAV labels* (``"joint"`` only): with no owners, relabelling the UAVs maps
      a plan to a plan with the same ``T`` (the backhaul graph and ``d_safe``
      ignore labels), so UAV 0 may serve CP 0.
    """
    m_, inst = sm.model, sm.instance
    if inst.num_cps == 0:
        return
    ms0 = [m for (m, k) in m_.Y if k == 0]
    if sm.options.assignment == "joint":
        m_.sym_label = pyo.Constraint(expr=m_.y[0, 0, 0] == 1)
    else:
        m_.sym_rotation = pyo.Constraint(expr=sum(m_.y[m, 0, 0] for m in ms0) == 1)
    if sm.num_stages > 1:
        m_.sym_used_first = pyo.Constraint(
            pyo.RangeSet(0, sm.num_stages - 2), rule=lambda _, s: m_.used[s] >= m_.used[s + 1]
        )


def build_stage_milp(instance: Instance, options: MilpOptions = MilpOptions()) -> StageModel:
    """Build the stage MILP of P2 for ``instance``."""
    K, M = instance.num_cps, instance.num_uavs
    S = options.stages if options.stages is not None else max(K, 1)
    if options.assignment == "region":
        pairs = [(cp.uav, k, 1) for k, cp in enumerate(instance.cps)]
    else:
        pairs = [(m, k, int(m == cp.uav)) for k, cp in enumerate(instance.cps) for m in range(M)]
    edges = [(i, j) for i in range(M + 1) for j in range(i + 1, M + 1)]
    sm = StageModel(
        model=pyo.ConcreteModel(name=f"p2-stage-{options.variant}-{instance.name}"),
        instance=instance,
        options=options,
        num_stages=S,
        pairs=pairs,
        edges=edges,
        box=position_box(instance, options.d_safe),
    )
    if options.d_safe:
        sm.notes.append(f"positions restricted to the box widened by M d_safe = {M * instance.d_safe} m")
    add_variables(sm)
    each_cp_served_once(sm)
    one_cp_at_a_time(sm)
    collector_at_cp(sm)
    stage_lasts_longest_hover(sm)
    flight_covers_every_uav(sm)
    if options.backhaul:
        edge_in_range_at_both_ends(sm)
        backhaul_tree_as_flow(sm)
    else:
        sm.notes.append("backhaul dropped: a relaxation, a lower bound only")
        for v in sm.model.a.values():
            v.fix(1.0)
    if options.d_safe:
        separation_at_stages(sm)
    slot_use(sm)
    if options.symmetry:
        break_symmetry(sm)
    if options.cuts:
        add_valid_cuts(sm)
    if options.hover_sync:
        hover_sync_cut(sm)
    if options.segment_cuts:
        segment_flight_cuts(sm)
    if options.conflicts:
        relay_conflict_cuts(sm)
    if options.hover_conflict:
        hover_conflict_cut(sm)
    if options.joint_bounds:
        joint_partition_cuts(sm)
    m_ = sm.model
    m_.T = pyo.Objective(expr=sum(m_.tau[s] for s in m_.S) + sum(m_.f[s] for s in m_.S), sense=pyo.minimize)
    return sm
