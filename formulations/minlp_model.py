r"""The stage model of P2 as a convex MINLP with exact norms, solved by Bonmin (docs/model.md section 8).

The same decisions and constraint families as the stage MILP
(:mod:`formulations.stage_milp`), but every Euclidean norm is exact instead of
a ``J``-gon. Sets: UAVs :math:`m \in \{0..M-1\}`, nodes :math:`i \in \{0..M\}`
(0 is the BS, :math:`m+1` is UAV :math:`m`), stage slots
:math:`s \in \{0..S-1\}` (cyclic), CPs :math:`k`, node pairs :math:`e = (i, j)`.

Variables: :math:`y_{mks} \in \{0,1\}` (UAV *m* collects CP *k* in stage *s*;
only the owner under ``"region"``), positions :math:`q_{ms} \in B` (the box of
:func:`formulations.stage_milp.position_box`), the hull offsets :math:`w_{ms}`,
stage hover :math:`\tau_s \ge 0`, flight :math:`f_s \ge 0`, edge switches
:math:`a_{es} \in \{0,1\}`, single-commodity flows :math:`g_{ijs} \ge 0`
and, without motion-only stages, :math:`used_s \in \{0,1\}`.

.. math::

    \min\ T = \sum_s \tau_s + \sum_s f_s

    \sum_{m,s} y_{mks} \ge 1 \ \forall k, \qquad \sum_k y_{mks} \le 1 \ \forall m, s
                                                         \qquad \text{(eqs. 7-10)}

    q_{ms} = \sum_k p_k y_{mks} + w_{ms},\ w_{ms} \in (1 - \textstyle\sum_k y_{mks}) B
                                                         \qquad \text{(P2's } \epsilon\text{-}\phi\text{)}

    \tau_s \ge \sum_k T_k y_{mks}                        \qquad \text{(eqs. 23-25)}

    \|q_{m,s+1} - q_{ms}\|^2 \le (v_{max} f_s + \varepsilon)^2
                                                         \qquad \text{(eqs. 15, 21-22)}

    \|q_{it} - q_{jt}\|^2 - r_e^2 - \bar M_e (1 - a_{es}) \le 0,\ t \in \{s, s+1\}
                                                         \qquad \text{(eqs. 11, 19-20; Prop. 1)}

    g_{ijs} \le M a_{es},\ \text{BS sends } M,\ \text{every UAV keeps } 1,\ \textstyle\sum_e a_{es} \ge M
                                                         \qquad \text{(eqs. 12-13)}

plus the symmetry breaking, the valid cuts and the eq. (24) option of the MILP
(same functions, same arguments for their validity).

Convexity (why Bonmin's B-BB is exact here)
-------------------------------------------
Every row is linear, or convex in *all* variables (binaries included), or
(the flights) a smooth row whose feasible set is convex and whose gradient on
the set's boundary is a positive multiple of a convex function's; the
objective is linear. So the continuous relaxation at every node of a branch
and bound (binaries in ``[0, 1]``, some fixed by bounds) is a convex problem,
and every KKT point Ipopt converges to is its global optimum (the argument of
:mod:`formulations.refine`: ``c . (y - x*) = -sum_i mu_i grad h_i(x*) . (y - x*)
>= -sum_i mu_i (h_i(y) - h_i(x*)) >= 0`` for every feasible ``y``):

* **flight**: ``g = ||d||^2 - (f + eps)^2`` with ``d = q_{m,s+1} - q_{m,s}``
  and ``f >= 0`` (scaled, ``v_max = 1``). On ``f >= 0`` the set ``g <= 0``
  is the convex cone ``||d|| <= f + eps``; on its boundary
  ``||d|| = f + eps >= eps > 0``, where ``grad g = 2 (d, -(f + eps)) =
  2 (f + eps) grad h`` for the convex ``h = ||d|| - f - eps``. Unlike
  ``||d|| <= f`` or ``||d||^2 <= f^2``, the gradient never vanishes (a
  transition in which nobody moves, ``d = 0, f = 0``, is no apex), and unlike
  ``sqrt(||d||^2 + eps^2) - eps <= f`` the curvature does not grow like
  ``1 / eps``: both made Ipopt fail on these NLPs. The row *relaxes* the
  exact flight by at most ``eps`` per transition (:data:`EPS_M` = 1 mm).
* **range**: ``h = ||q_i - q_j||^2 - r^2 - Mbar (1 - a)``: a convex quadratic
  in ``q`` plus a linear function of ``a``, so jointly convex in ``(q, a)``.
  For ``a = 1`` it is the exact range, for ``a = 0`` it must be void on the
  box: ``Mbar = max_{q in B} ||q_i - q_j||^2 - r^2``, i.e. the largest squared
  distance in the box (``span_x^2 + span_y^2`` between two UAVs; the farthest
  corner's squared distance from the BS for a BS edge) minus ``r^2``. The
  maximum is attained at a corner, so no smaller constant is valid; where it
  is not positive the edge is in range anywhere in the box and needs no row.
* everything else (assignment, hull form, hover, flows, cuts, symmetry,
  eq. 24) is linear, written as in :mod:`formulations.stage_milp`.

Numerics: what Ipopt needs at every node
----------------------------------------
A branch and bound fixes binaries by bounds, and an interior-point method
is fragile where the rows then leave no interior or are dependent; on the
first version of this model Ipopt called feasible nodes infeasible, or failed,
in a few percent of the node NLPs, which made Bonmin prune optima and report
wrong ones. Hence (each keeps the optimum of the exact model up to
``SLAB``-sized relaxations; :data:`SLAB` = 1e-7 in scaled units, 0.3 mm):

* rows that would pin variables get ``SLAB`` of slack: one CP at a time,
  the hull offsets ``w``, the flow capacities of off edges (their total stays
  far below the one unit a UAV needs, so connectivity is exact for binary
  ``a``), the tree size, the eq. (24) rows; each CP served ``>= 1 - SLAB``
  rather than ``= 1`` (:func:`each_cp_served_once`); upper bounds no optimum
  needs (``tau``, ``f``, ``g``) are widened by ``SLAB``;
* no dependent equalities (the BS's flow balance, the sum of the others, is
  left out) and no duplicates of bounds (the hull rows on a box side at 0,
  the valid cuts merged into one row per left side); the symmetry breaking
  is written as fixed bounds;
* Bonmin's own Ipopt defaults for MINLP are set back to Ipopt's
  (:func:`bonmin_options`).

On 2,700 node NLPs with binaries fixed at an optimum's values (so feasible),
Ipopt then reported none infeasible and failed on none (19 false
infeasibilities with Bonmin's defaults).

Scaling: positions are measured from the BS in units of
``L = max(r_u2u, r_u2b)``, times in units of ``L / v_max``; the objective is
converted back to seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formulations.milp_solve import tree_from
from formulations.stage_milp import position_box
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan

__all__ = ["EPS_M", "MERGE_TOL_M", "SLAB", "MinlpModel", "build_minlp", "initial_point", "stage_plan_from_solution"]


EPS_M = 1e-3
"""``eps`` of the flight rows, in metres: the model's flights are relaxed by at most this per transition."""

MERGE_TOL_M = 0.01
"""Metres within which a slot that serves nothing counts as an idle copy of the stage before it."""

SLAB = 1e-7
"""Slack (scaled units) on the rows that would otherwise pin variables at every node (module docstring)."""


# -- the model ------------------------------------------------------------------------
@dataclass
class MinlpModel:
    """A built MINLP: CasADi symbols, bounds, the discrete flags and index maps."""

    instance: Instance
    assignment: str
    num_stages: int
    motion_only: bool
    pairs: list[tuple[int, int]]  # (m, k) allowed
    edges: list[tuple[int, int]]
    box: tuple[np.ndarray, np.ndarray]  # scaled, BS at the origin
    length: float  # L, metres per unit
    time_unit: float  # L / v_max, seconds per unit
    xs: list = field(default_factory=list)
    lbx: list[float] = field(default_factory=list)
    ubx: list[float] = field(default_factory=list)
    discrete: list[bool] = field(default_factory=list)
    rows: list = field(default_factory=list)
    lbg: list[float] = field(default_factory=list)
    ubg: list[float] = field(default_factory=list)
    families: dict[str, int] = field(default_factory=dict)
    index: dict[str, dict] = field(default_factory=dict)
    objective: Any = None
    notes: list[str] = field(default_factory=list)

    # -- helpers
    def var(self, group: str, key, lb: float, ub: float, discrete: bool = False):
        import casadi as ca

        sym = ca.SX.sym(f"{group}_{len(self.xs)}")
        self.index.setdefault(group, {})[key] = len(self.xs)
        self.xs.append(sym)
        self.lbx.append(float(lb))
        self.ubx.append(float(ub))
        self.discrete.append(bool(discrete))
        return sym

    def sym(self, group: str, key):
        return self.xs[self.index[group][key]]

    def row(self, family: str, expr, lb: float, ub: float) -> None:
        self.rows.append(expr)
        self.lbg.append(float(lb))
        self.ubg.append(float(ub))
        self.families[family] = self.families.get(family, 0) + 1

    def ks(self, m: int) -> list[int]:
        return [k for (mm, k) in self.pairs if mm == m]

    def node(self, i: int, s: int):
        """Position of node ``i`` at stage ``s`` (the BS is the origin)."""
        return (0.0, 0.0) if i == 0 else (self.sym("q", (i - 1, s, 0)), self.sym("q", (i - 1, s, 1)))

    @property
    def num_vars(self) -> int:
        return len(self.xs)

    @property
    def num_binaries(self) -> int:
        return sum(self.discrete)


def add_variables(mm: MinlpModel) -> None:
    """Decision variables (docs/model.md section 8), with the bounds of the MILP in scaled units."""
    inst, S = mm.instance, mm.num_stages
    M = inst.num_uavs
    lo, hi = mm.box
    for s in range(S):
        for m, k in mm.pairs:
            mm.var("y", (m, k, s), 0.0, 1.0, discrete=True)
        for m in range(M):
            for c in range(2):
                mm.var("q", (m, s, c), lo[c], hi[c])
            for c in range(2):
                # w lies in (1 - sum y) B (+ the slab) and B holds the origin: B's bounds bound w
                mm.var("w", (m, s, c), min(lo[c], 0.0) - SLAB, max(hi[c], 0.0) + SLAB)
        hmax = float(inst.hover.max()) if inst.num_cps else 0.0
        # upper bounds that no optimum needs, widened by the slab so that no row pins them
        mm.var("tau", s, 0.0, hmax / mm.time_unit + SLAB)
        mm.var("f", s, 0.0, float(np.hypot(*(hi - lo))) + SLAB)  # a flight is at most the box's diagonal
        for e in mm.edges:
            mm.var("a", (e, s), 0.0, 1.0, discrete=True)
        for i, j in mm.edges:
            mm.var("g", (i, j, s), 0.0, float(M) + SLAB)
            mm.var("g", (j, i, s), 0.0, float(M) + SLAB)
        if not mm.motion_only:
            mm.var("used", s, 0.0, 1.0, discrete=True)


def each_cp_served_once(mm: MinlpModel) -> None:
    """Every CP is collected in some stage by some UAV (eqs. 7 and 9).

    Written ``sum_{m,s} y_{mks} >= 1`` (the MILP has ``= 1``): a second
    service of a CP only adds constraints (the UAV pinned at the CP, a longer
    stage), so dropping it keeps a plan feasible and never lengthens it; the
    optimum is the same, and the plan read back keeps the first service
    (:func:`stage_plan_from_solution`). The inequality spares Ipopt the
    implicit equalities ``y = 0`` that an equality row creates at every node
    where one of its binaries is fixed at 1 (and ``1 - SLAB`` for the same
    reason where all but one are fixed at 0; the same for binary ``y``).
    """
    for k in range(mm.instance.num_cps):
        expr = sum(mm.sym("y", (m, kk, s)) for (m, kk) in mm.pairs if kk == k for s in range(mm.num_stages))
        mm.row("served_once", expr, 1.0 - SLAB, math.inf)


def one_cp_at_a_time(mm: MinlpModel) -> None:
    """A UAV collects at most one CP per stage (eqs. 8, 10).

    ``sum_k y_{mks} <= 1 + SLAB``: the same for binary ``y``; the slab keeps an
    interior where a binary of the row is fixed at 1 (module docstring).
    """
    for m in range(mm.instance.num_uavs):
        if not mm.ks(m):
            continue
        for s in range(mm.num_stages):
            mm.row("one_at_a_time", sum(mm.sym("y", (m, k, s)) for k in mm.ks(m)), -math.inf, 1.0 + SLAB)


def collector_at_cp(mm: MinlpModel) -> None:
    r"""A UAV that collects CP *k* is at :math:`p_k` (P2's :math:`\epsilon`-:math:`\phi` constraint).

    The convex hull of "at one of its CPs, or anywhere in the box", as in the
    MILP: :math:`q = \sum_k p_k y_k + w`, :math:`w \in (1 - \sum_k y_k) B`,
    widened by ``SLAB`` on every side (module docstring): a collector may sit
    up to ``SLAB L`` (per coordinate) from its CP in the model, a relaxation;
    the plan read back puts it exactly on the CP. The bounds of ``w`` are
    those of ``B`` (which holds the BS, the origin) widened alike, so a side
    of ``B`` at 0 needs no row (a duplicate of an active bound would make the
    Jacobian rank-deficient).
    """
    inst = mm.instance
    xy = (inst.cp_xy - np.asarray(inst.bs, float)) / mm.length
    lo, hi = mm.box
    for m in range(inst.num_uavs):
        for s in range(mm.num_stages):
            served = sum(mm.sym("y", (m, k, s)) for k in mm.ks(m)) if mm.ks(m) else 0.0
            for c in range(2):
                q, w = mm.sym("q", (m, s, c)), mm.sym("w", (m, s, c))
                at = sum(float(xy[k, c]) * mm.sym("y", (m, k, s)) for k in mm.ks(m)) if mm.ks(m) else 0.0
                mm.row("at_cp", q - at - w, 0.0, 0.0)
                if lo[c] != 0:
                    mm.row("w_lo", w - float(lo[c]) * (1 - served), -SLAB, math.inf)
                if hi[c] != 0:
                    mm.row("w_hi", w - float(hi[c]) * (1 - served), -math.inf, SLAB)


def stage_lasts_longest_hover(mm: MinlpModel) -> None:
    r"""A stage lasts as long as its longest collection (eqs. 23-25, Lemma 1).

    :math:`\tau_s \ge \sum_k T_k y_{mks}` for every UAV, as in the MILP.
    """
    inst = mm.instance
    for m in range(inst.num_uavs):
        if not mm.ks(m):
            continue
        for s in range(mm.num_stages):
            load = sum(inst.cps[k].hover / mm.time_unit * mm.sym("y", (m, k, s)) for k in mm.ks(m))
            mm.row("stage_hover", mm.sym("tau", s) - load, 0.0, math.inf)


def flight_covers_every_uav(mm: MinlpModel) -> None:
    r"""All UAVs fly to the next stage together; the farthest sets :math:`f_s` (eqs. 15, 21-22).

    :math:`\|q_{m,s+1} - q_{ms}\|^2 - (v_{max} f_s + \varepsilon)^2 \le 0` with
    :math:`f_s \ge 0` (``v_max = 1`` in the scaled units): on ``f >= 0`` its
    feasible set is the convex cone ``||d|| <= f + eps``, a relaxation of the
    exact ``||d|| <= f`` by ``eps`` (:data:`EPS_M` metres) of flight. The row
    is smooth, and on the boundary of its set ``||d|| = f + eps >= eps > 0``,
    so its gradient never vanishes there; it is a positive multiple of the
    gradient of the convex ``||d|| - f - eps`` (module docstring).
    """
    inst, S = mm.instance, mm.num_stages
    eps = EPS_M / mm.length
    for s in range(S):
        t = (s + 1) % S
        f = mm.sym("f", s)
        for m in range(inst.num_uavs):
            dx = mm.sym("q", (m, t, 0)) - mm.sym("q", (m, s, 0))
            dy = mm.sym("q", (m, t, 1)) - mm.sym("q", (m, s, 1))
            mm.row("flight", dx * dx + dy * dy - (f + eps) * (f + eps), -math.inf, 0.0)


def range_big_m(mm: MinlpModel, i: int, j: int) -> float:
    """``Mbar`` of edge ``(i, j)``: the largest squared distance in the box less ``r^2`` (scaled).

    UAV-UAV: ``span_x^2 + span_y^2`` (two opposite corners); BS-UAV: the
    farthest corner's squared distance from the BS. Attained, hence the
    smallest valid constant; not positive means the edge is always in range.
    """
    lo, hi = mm.box
    r = mm.instance.range_between(i, j) / mm.length
    if i == 0:  # the BS is the origin
        far = sum(max(lo[c] ** 2, hi[c] ** 2) for c in range(2))
    else:
        far = float(((hi - lo) ** 2).sum())
    return float(far - r * r)


def edge_in_range_at_both_ends(mm: MinlpModel) -> None:
    r"""An edge switched on for transition *s* is in range at stage *s* and at *s+1* (Prop. 1).

    :math:`\|q_i - q_j\|^2 - r_e^2 - \bar M_e (1 - a_{es}) \le 0` at both ends,
    exact in the norm and jointly convex in ``(q, a)``; :func:`range_big_m`
    gives ``Mbar``. By Proposition 1 (the distance of two points moving
    linearly in step is convex in time) the edge then stays in range during
    the whole transition.
    """
    S = mm.num_stages
    for (i, j) in mm.edges:
        r = mm.instance.range_between(i, j) / mm.length
        bm = range_big_m(mm, i, j)
        if bm <= 0:
            continue  # the box keeps this edge in range anyway
        for s in range(S):
            a = mm.sym("a", ((i, j), s))
            for t in sorted({s, (s + 1) % S}):
                (xi, yi), (xj, yj) = mm.node(i, t), mm.node(j, t)
                d2 = (xi - xj) ** 2 + (yi - yj) ** 2
                mm.row("in_range", d2 - r * r - bm * (1 - a), -math.inf, 0.0)


def backhaul_tree_as_flow(mm: MinlpModel) -> None:
    """Every transition's switched-on edges connect the UAVs to the BS (eqs. 12-13).

    Single commodity, as the MILP's ``flow="single"``: the BS sends ``M``
    units, every UAV keeps one (the BS's balance row, the sum of the UAVs',
    is left out: Ipopt needs independent equalities), an arc carries at most ``M`` where its edge
    is on (and ``SLAB`` where it is off, which keeps an interior for Ipopt:
    all off arcs together carry less than the one unit a UAV needs, so for
    binary ``a`` every UAV is still joined to the BS by on edges). Some
    spanning tree of on-edges then exists; ``sum_e a_es >= M`` is valid (a
    spanning tree of ``M + 1`` nodes has ``M`` edges).
    """
    M = mm.instance.num_uavs
    arcs = list(mm.edges) + [(j, i) for (i, j) in mm.edges]
    for s in range(mm.num_stages):
        for (i, j) in arcs:
            e = (min(i, j), max(i, j))
            mm.row("g_cap", mm.sym("g", (i, j, s)) - M * mm.sym("a", (e, s)), -math.inf, SLAB)
        for n in range(1, M + 1):  # the BS's row is the sum of these: dropped, so the equalities are independent
            out = sum(mm.sym("g", (i, j, s)) for (i, j) in arcs if i == n)
            inn = sum(mm.sym("g", (i, j, s)) for (i, j) in arcs if j == n)
            mm.row("g_balance", out - inn, -1.0, -1.0)
        mm.row("tree_size", sum(mm.sym("a", (e, s)) for e in mm.edges), float(M) - SLAB, math.inf)


def motion_only_stages(mm: MinlpModel) -> None:
    """Stages that serve nothing: allowed, or (eq. 24) reduced to empty slots.

    As the MILP: with ``motion_only=False`` a slot that serves nothing leaves
    every UAV where it was (``|q_{m,s} - q_{m,s-1}| <= span used_s`` per
    coordinate, ``span`` the box's width; ``SLAB`` of slack on these rows
    and on ``used_s >= y_{mks}``), so it is no stage at all.
    """
    if mm.motion_only:
        return
    lo, hi = mm.box
    S = mm.num_stages
    for s in range(S):
        used = mm.sym("used", s)
        for (m, k) in mm.pairs:
            mm.row("used_if_serving", used - mm.sym("y", (m, k, s)), -SLAB, math.inf)
        mm.row("serving_if_used", used - sum(mm.sym("y", (m, k, s)) for (m, k) in mm.pairs), -math.inf, SLAB)
        prev = (s - 1) % S
        for m in range(mm.instance.num_uavs):
            for c in range(2):
                diff = mm.sym("q", (m, s, c)) - mm.sym("q", (m, prev, c))
                span = float(hi[c] - lo[c])
                mm.row("unused_still", diff - span * used, -math.inf, SLAB)
                mm.row("unused_still", -diff - span * used, -math.inf, SLAB)


def break_symmetry(mm: MinlpModel) -> None:
    """Valid symmetry breaking, the MILP's (:func:`formulations.stage_milp.break_symmetry`).

    Rotation: the stage serving CP 0 is slot 0 (a cycle's rotation changes
    nothing). UAV labels (``"joint"``): UAV 0 serves CP 0. Empty slots last
    (``motion_only=False``). The first two are written as variable bounds
    (``y`` of CP 0 fixed: 1 for the serving UAV in slot 0, 0 elsewhere), which
    Ipopt removes from the NLP, rather than as rows.
    """
    if mm.instance.num_cps == 0:
        return
    first = 0 if mm.assignment == "joint" else mm.instance.cps[0].uav
    for (m, k) in mm.pairs:
        if k != 0:
            continue
        for s in range(mm.num_stages):
            i = mm.index["y"][(m, k, s)]
            mm.lbx[i] = mm.ubx[i] = 1.0 if (m == first and s == 0) else 0.0
    if not mm.motion_only:
        for s in range(mm.num_stages - 1):
            mm.row("sym_used_first", mm.sym("used", s) - mm.sym("used", s + 1), -SLAB, math.inf)


def add_valid_cuts(mm: MinlpModel, t_low: float | None, tour_bounds: tuple[float, ...] | None) -> None:
    r"""Valid inequalities, the MILP's (:func:`formulations.stage_milp.add_valid_cuts`).

    :math:`\sum_s \tau_s \ge \max_k T_k`, :math:`\ge \sum_k T_k / M`; in region
    mode :math:`\ge \sum_{k \in C_m} T_k`, :math:`\sum_s f_s \ge TSP_m / v_{max}`
    (proven tour bounds) and :math:`T \ge T_{low}` (eq. 28). True of every plan
    of the exact stage model, so they cut nothing off. Rows with the same left
    side are merged into one with the largest right side (equivalent, and
    parallel active rows would make the Jacobian rank-deficient for Ipopt).
    """
    inst = mm.instance
    if inst.num_cps == 0:
        return
    u = mm.time_unit
    hov = inst.hover
    total_tau = sum(mm.sym("tau", s) for s in range(mm.num_stages))
    total_f = sum(mm.sym("f", s) for s in range(mm.num_stages))
    hover_rhs = [float(hov.max()), float(hov.sum()) / inst.num_uavs]
    if mm.assignment == "region":
        hover_rhs += [float(hov[inst.cps_of(m)].sum()) for m in range(inst.num_uavs)]
    mm.row("cut_hover", total_tau, max(hover_rhs) / u, math.inf)
    if mm.assignment == "region":
        if tour_bounds is not None and max(tour_bounds) > 0:
            mm.row("cut_tour", total_f, float(max(tour_bounds)) / mm.length, math.inf)
        if t_low is not None:
            mm.row("cut_t_low", total_tau + total_f, float(t_low) / u, math.inf)


def build_minlp(
    instance: Instance,
    *,
    assignment: str = "region",
    stages: int | None = None,
    motion_only: bool = True,
    cuts: bool = True,
    symmetry: bool = True,
    t_low: float | None = None,
    tour_bounds: tuple[float, ...] | None = None,
) -> MinlpModel:
    """Build the convex MINLP of the stage model of P2 for ``instance`` (module docstring)."""
    if assignment not in ("region", "joint"):
        raise InputError("assignment", assignment, "expected one of region, joint")
    if stages is not None and stages < 1:
        raise InputError("stages", stages, "at least one stage is needed")
    K, M = instance.num_cps, instance.num_uavs
    S = stages if stages is not None else max(K, 1)
    if assignment == "region":
        pairs = [(cp.uav, k) for k, cp in enumerate(instance.cps)]
    else:
        pairs = [(m, k) for k in range(K) for m in range(M)]
    L = max(instance.r_u2u, instance.r_u2b)
    lo, hi = position_box(instance, False)
    bs = np.asarray(instance.bs, float)
    mm = MinlpModel(
        instance=instance, assignment=assignment, num_stages=S, motion_only=motion_only, pairs=pairs,
        edges=[(i, j) for i in range(M + 1) for j in range(i + 1, M + 1)],
        box=((lo - bs) / L, (hi - bs) / L), length=L, time_unit=L / instance.v_max,
    )
    add_variables(mm)
    each_cp_served_once(mm)
    one_cp_at_a_time(mm)
    collector_at_cp(mm)
    stage_lasts_longest_hover(mm)
    flight_covers_every_uav(mm)
    edge_in_range_at_both_ends(mm)
    backhaul_tree_as_flow(mm)
    motion_only_stages(mm)
    if symmetry:
        break_symmetry(mm)
    if cuts:
        add_valid_cuts(mm, t_low, tour_bounds)
    mm.objective = sum(mm.sym("tau", s) for s in range(S)) + sum(mm.sym("f", s) for s in range(S))
    return mm


# -- warm start and read-back ------------------------------------------------------------
def initial_point(mm: MinlpModel, plan: StagePlan | None) -> tuple[np.ndarray, str | None]:
    """A full primal point from ``plan`` (``None``: the box's centre-free default), and why not if unfit."""
    x0 = np.zeros(mm.num_vars)
    if plan is None:
        return x0, None
    inst, S, M = mm.instance, mm.num_stages, mm.instance.num_uavs
    if len(plan.stages) > S:
        return x0, f"{len(plan.stages)} stages > S = {S}"
    if not mm.motion_only and any(not st.serve for st in plan.stages):
        return x0, "has motion-only stages, which this model forbids"
    stages = list(plan.stages) + [Stage(plan.stages[-1].xy, (), plan.stages[-1].tree)] * (S - len(plan.stages))
    k0 = next((s for s, st in enumerate(stages) if any(k == 0 for _, k in st.serve)), 0)
    stages = stages[k0:] + stages[:k0]  # the symmetry breaking puts CP 0 in slot 0
    sp = StagePlan(tuple(stages))
    tau, fly = sp.hovers(inst), sp.flights(inst)
    bs = np.asarray(inst.bs, float)
    xyk = (inst.cp_xy - bs) / mm.length
    ix = mm.index

    def put(group, key, value):
        x0[ix[group][key]] = value

    for s, st in enumerate(stages):
        pos = (st.xy - bs) / mm.length
        for m, k in st.serve:
            if (m, k, s) not in ix["y"]:
                return x0, f"serves ({m}, {k}), which this assignment does not allow"
            put("y", (m, k, s), 1.0)
        for m in range(M):
            served = [k for mm_, k in st.serve if mm_ == m]
            base = xyk[served[0]] if served else np.zeros(2)
            for c in range(2):
                put("q", (m, s, c), float(pos[m, c]))
                put("w", (m, s, c), float(pos[m, c] - base[c]))
        put("tau", s, float(tau[s]) / mm.time_unit)
        put("f", s, float(fly[s]) / mm.time_unit)
        edges = {tuple(sorted(e)) for e in st.tree}
        tree = tree_from(sorted(edges), M)
        if tree is None:
            return x0, f"stage {s}: its tree does not span the BS and the UAVs"
        for e in mm.edges:
            put("a", (e, s), 1.0 if e in edges else 0.0)
        parent = {c: p for p, c in tree}
        for o in range(1, M + 1):  # route every UAV's unit along the tree
            node = o
            while node != 0:
                p = parent[node]
                x0[ix["g"][(p, node, s)]] += 1.0
                node = p
        if not mm.motion_only:
            put("used", s, 1.0 if st.serve else 0.0)
    return x0, None


def stage_plan_from_solution(mm: MinlpModel, x: np.ndarray, method: str = "minlp") -> StagePlan | None:
    """The stage plan of a solution vector, like :func:`formulations.solve.stage_plan_from_model`.

    Serve pairs from binaries > 0.5 (a CP served twice keeps its first
    service, see :func:`each_cp_served_once`), served positions snapped
    exactly onto their CPs, tree = BFS tree of the switched-on edges (``None``
    if they do not span). A slot that serves nothing and moves nobody (within
    :data:`MERGE_TOL_M`: the model's relaxations let a UAV drift by about
    ``EPS_M`` in a transition of zero flight) is merged into the stage before
    it, which then takes the *later* slot's tree: that tree is in range at the
    merged positions and at the next stage, so it covers the merged stage's
    outgoing transition.
    """
    inst, S, M = mm.instance, mm.num_stages, mm.instance.num_uavs
    bs = np.asarray(inst.bs, float)
    ix = mm.index
    raw = []
    done: set[int] = set()
    for s in range(S):
        xy = np.array([[x[ix["q"][(m, s, c)]] for c in range(2)] for m in range(M)]) * mm.length + bs
        serve = tuple(sorted((m, k) for (m, k) in mm.pairs if x[ix["y"][(m, k, s)]] > 0.5 and k not in done))
        done.update(k for _, k in serve)
        for m, k in serve:
            xy[m] = inst.cp_xy[k]
        tree = tree_from([e for e in mm.edges if x[ix["a"][(e, s)]] > 0.5], M)
        if tree is None:
            return None
        raw.append(Stage(xy, serve, tree))

    def idle_copy(st: Stage, prev: Stage) -> bool:
        return not st.serve and np.allclose(st.xy, prev.xy, rtol=0.0, atol=MERGE_TOL_M)

    keep: list[Stage] = [raw[0]]
    for st in raw[1:]:
        if idle_copy(st, keep[-1]):
            keep[-1] = Stage(keep[-1].xy, keep[-1].serve, st.tree)
        else:
            keep.append(st)
    if len(keep) > 1 and idle_copy(keep[0], keep[-1]):  # the cycle closes on an idle copy
        keep[-1] = Stage(keep[-1].xy, keep[-1].serve, keep[0].tree)
        keep = keep[1:]
    return StagePlan(tuple(keep), method=method, assignment=mm.assignment)
