r"""The stage model of P2 as a convex MINLP with exact norms, solved by Bonmin (MODEL.md section 8).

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

Certificates
------------
Bonmin's ``B-BB`` is a branch and bound whose node bounds are these NLP
relaxations solved by Ipopt; for a convex MINLP it is an exact algorithm, up
to the tolerances listed in :func:`bonmin_options`. When it ends with
``SUCCESS`` and its log shows no failed node NLP, the optimum is proven, and
``lower_bound = objective - slack`` (:func:`proven_lower_bound`); the model
relaxes the exact one (``eps``, ``SLAB``), so this bounds the exact stage
model. Bonmin through CasADi reports no dual bound otherwise (time limit,
failures: ``lower_bound = None``; the best bound Cbc prints is recorded in the
notes only). The upper bound is always a verified plan, its completion time
recomputed exactly.

``d_safe`` (eq. 14) is not modelled (nonconvex), like the MILP's default; the
plan read back goes through :class:`formulations.solve.BestPlan`, which
repairs a separation breach or does not count the plan. ``polygon`` and
``threads`` are accepted for a common signature and ignored (the norms are
exact; B-BB runs on one thread).

Scaling: positions are measured from the BS in units of
``L = max(r_u2u, r_u2b)``, times in units of ``L / v_max``; the objective is
converted back to seconds.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import pickle
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formulations.solve import BestPlan, Candidate, MilpRun, SolveResult, _tree_from
from formulations.stage_milp import position_box
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan

__all__ = [
    "EPS_M",
    "ABS_GAP_S",
    "NLP_SLACK_S",
    "MinlpModel",
    "build_minlp",
    "bonmin_options",
    "proven_lower_bound",
    "solve_minlp",
]

EPS_M = 1e-3
"""``eps`` of the flight rows, in metres: the model's flights are relaxed by at most this per transition."""

MERGE_TOL_M = 0.01
"""Metres within which a slot that serves nothing counts as an idle copy of the stage before it."""

ABS_GAP_S = 1e-5
"""Bonmin's absolute gap (``allowable_gap``) and cutoff decrement (``cutoff_decr``), in seconds."""

NLP_SLACK_S = 1e-5
"""Allowance for Ipopt's tolerance in a node bound, in seconds (added to the proven lower bound's slack)."""

SLAB = 1e-7
"""Slack (scaled units) on the rows that would otherwise pin variables at every node (module docstring)."""

OPTIMAL_GAP = 1e-5
"""Relative gap (or ``10 ABS_GAP_S`` absolute) within which a proven result is called ``optimal``: the
model's relaxations (``EPS_M``, ``SLAB``) and tolerances leave its bound a few 1e-6 below the exact optimum."""

IPOPT_TOL = 1e-8
"""Ipopt's tolerance inside Bonmin, in the scaled units."""

IPOPT_MAX_ITER = 1000
"""Ipopt's iteration limit per node NLP (a node that needs more is a failure, which voids the proof)."""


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
    """Decision variables (MODEL.md section 8), with the bounds of the MILP in scaled units."""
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
def _initial_point(mm: MinlpModel, plan: StagePlan | None) -> tuple[np.ndarray, str | None]:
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
        tree = _tree_from(sorted(edges), M)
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
        tree = _tree_from([e for e in mm.edges if x[ix["a"][(e, s)]] > 0.5], M)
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


# -- Bonmin ----------------------------------------------------------------------------
def bonmin_options(mm: MinlpModel, *, time_limit: float | None, gap: float | None,
                   cutoff: float | None, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The Bonmin (and inner Ipopt) options, as CasADi ``nlpsol`` options.

    - ``algorithm = B-BB``: NLP-based branch and bound, exact for a convex MINLP.
    - ``node_comparison = best-bound``: the open node with the smallest bound
      first, so that a time limit leaves the best bound possible.
    - ``allowable_gap`` (absolute) and ``cutoff_decr``: :data:`ABS_GAP_S`
      seconds; ``allowable_fraction_gap`` = ``gap`` (0 by default). These
      (with the NLP slack) are what "optimal" means.
    - ``nlp_failure_behavior = fathom``: a node whose NLP Ipopt cannot solve
      is dropped instead of ending the whole search (with ``stop``, Bonmin
      throws and the incumbent is lost). Every such failure appears in the
      log, and :func:`solve_minlp` then does not trust the proof.
    - ``num_retry_unsolved_random_point = 2``: a failed NLP is first retried
      from two random points.
    - ``time_limit``: the whole search (Bonmin measures CPU seconds).
    - ``cutoff``: from a warm start's completion time, if any.
    - Ipopt: ``tol = constr_viol_tol =`` :data:`IPOPT_TOL` (scaled units),
      ``bound_relax_factor = 1e-10``, ``max_iter`` :data:`IPOPT_MAX_ITER`;
      Bonmin's own Ipopt defaults for MINLP (``mu_oracle probing``,
      ``expect_infeasible_problem yes``, ``required_infeasibility_reduction
      0.1``, ``gamma_theta 1e-4``) are set back to Ipopt's (``quality-function``,
      ``no``, ``0.9``, ``1e-5``): on these NLPs they made Ipopt report
      feasible nodes infeasible several times as often. Output off
      (``print_level 0``, ``sb yes``); Bonmin's own log (one line per node
      NLP, ``nlp_log_level 1``) is captured and read.
    - ``extra``: any further options (Bonmin's or Ipopt's names), last.
    """
    u = mm.time_unit
    o: dict[str, Any] = {
        "algorithm": "B-BB",
        "node_comparison": "best-bound",
        "allowable_gap": ABS_GAP_S / u,
        "allowable_fraction_gap": 0.0 if gap is None else float(gap),
        "cutoff_decr": ABS_GAP_S / u,
        "nlp_failure_behavior": "fathom",
        "num_retry_unsolved_random_point": 2,
        "tol": IPOPT_TOL,
        "constr_viol_tol": IPOPT_TOL,
        "bound_relax_factor": 1e-10,
        "mu_strategy": "adaptive",
        "mu_oracle": "quality-function",
        "expect_infeasible_problem": "no",
        "required_infeasibility_reduction": 0.9,
        "gamma_theta": 1e-5,
        "max_iter": IPOPT_MAX_ITER,
        "print_level": 0,
        "sb": "yes",
        "bb_log_level": 1,
        "nlp_log_level": 1,  # one line per node NLP: how failures are detected (_nlp_failures)
    }
    if time_limit is not None:
        o["time_limit"] = float(time_limit)
    if cutoff is not None:
        o["cutoff"] = float(cutoff) / u
    o.update(extra or {})
    return {f"bonmin.{k}": v for k, v in o.items()}


def proven_lower_bound(objective_s: float, gap: float | None) -> float:
    """The lower bound a proven-optimal B-BB certifies, in seconds.

    ``objective - (ABS_GAP_S + ABS_GAP_S + NLP_SLACK_S) - gap |objective|``:
    Bonmin stops when the best open bound is within ``allowable_gap`` or
    ``allowable_fraction_gap`` of the incumbent, a node whose bound is within
    ``cutoff_decr`` of it is pruned, and every node bound is an Ipopt optimum
    accurate to about ``NLP_SLACK_S``. The model relaxes the exact flights
    (module docstring), so the bound holds for the exact stage model.
    """
    rel = 0.0 if gap is None else float(gap)
    return objective_s - 2 * ABS_GAP_S - NLP_SLACK_S - rel * abs(objective_s)


_NODES = re.compile(r"took\s+(\d+)\s+iterations\s+and\s+(\d+)\s+nodes")
_BEST_POSSIBLE = re.compile(r"best possible\s+([-+0-9.eE]+)")
_NUMBER = re.compile(r"^r?\d+$")

# The child process that runs Bonmin: it needs only CasADi (a crash of the
# native solver, e.g. a segmentation fault, then ends the child, not the caller).
_CHILD = r"""
import pickle, sys
import casadi as ca
with open(sys.argv[1], "rb") as fh:
    job = pickle.load(fh)
F = ca.Function.deserialize(job["nlp"])
x = ca.SX.sym("x", job["n"])
f, g = F(x)
solver = ca.nlpsol("p2_minlp", "bonmin", {"x": x, "f": f, "g": g}, job["opts"])
out = solver(x0=job["x0"], lbx=job["lbx"], ubx=job["ubx"], lbg=job["lbg"], ubg=job["ubg"])
stats = solver.stats()
sys.stdout.flush()
with open(sys.argv[2], "wb") as fh:
    pickle.dump({"x": [float(v) for v in ca.DM(out["x"]).full().ravel()], "f": float(out["f"]),
                 "status": str(stats.get("return_status", "unknown"))}, fh)
"""


@dataclass(frozen=True)
class _BonminOutcome:
    x: np.ndarray | None
    f: float | None
    status: str  # Bonmin's return status, or "crashed", "killed", "exception"
    log: str
    detail: str = ""


def _nlp_failures(log: str) -> tuple[int, int]:
    """Node NLPs that Ipopt did not solve, and those it called infeasible at a feasible point.

    Reads Bonmin's ``NLP0014I`` lines (number, status, value, iterations,
    time): a status other than ``OPT`` or ``INFEAS`` is a failure; ``INFEAS``
    with a value (the infeasibility Ipopt ended at) below 1e-6 is a suspect
    claim, the threshold below which Bonmin's own strong branching treats it
    as unknown. In the runs measured the suspects were children evaluated
    just after an incumbent of the same value was found (pruned by the
    cutoff, rightly), so only failures void a proof.
    """
    failed = suspect = 0
    for line in log.splitlines():
        if not line.startswith("NLP0014I"):
            continue
        fields = [t for t in line.split()[1:] if t != "*" and not _NUMBER.match(t)]
        status = fields[0] if fields else ""
        if status not in ("OPT", "INFEAS"):
            failed += 1
        elif status == "INFEAS":
            try:
                if abs(float(fields[1])) < 1e-6:
                    suspect += 1
            except (IndexError, ValueError):
                suspect += 1
    return failed, suspect


def _solve_bonmin(mm: MinlpModel, x0: np.ndarray, opts: dict[str, Any], *, isolate: bool = True,
                  kill_after: float | None = None) -> _BonminOutcome:
    """Run Bonmin on the model: in a child process (``isolate``) or in this one."""
    import casadi as ca

    xs = ca.vertcat(*mm.xs)
    full = {"discrete": mm.discrete, "print_time": False, "error_on_fail": False, **opts}
    bounds = dict(x0=[float(v) for v in x0], lbx=mm.lbx, ubx=mm.ubx, lbg=mm.lbg, ubg=mm.ubg)
    if not isolate:
        solver = ca.nlpsol("p2_minlp", "bonmin", {"x": xs, "f": mm.objective, "g": ca.vertcat(*mm.rows)}, full)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):  # CasADi routes Bonmin's and Cbc's messages to sys.stdout
            out = solver(**bounds)
        stats = solver.stats()
        return _BonminOutcome(np.array(out["x"], dtype=float).reshape(-1), float(out["f"]),
                              str(stats.get("return_status", "unknown")), log.getvalue())
    F = ca.Function("p2_nlp", [xs], [mm.objective, ca.vertcat(*mm.rows)])
    job = {"nlp": F.serialize(), "n": mm.num_vars, "opts": full, **bounds}
    with tempfile.TemporaryDirectory(prefix="minlp-") as tmp:
        src, dst = os.path.join(tmp, "job.pkl"), os.path.join(tmp, "out.pkl")
        with open(src, "wb") as fh:
            pickle.dump(job, fh)
        try:
            proc = subprocess.run([sys.executable, "-c", _CHILD, src, dst], capture_output=True, text=True,
                                  timeout=kill_after)
        except subprocess.TimeoutExpired as exc:
            log = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
            return _BonminOutcome(None, None, "killed", log, f"still running after {kill_after:.0f} s; killed")
        if proc.returncode != 0 or not os.path.exists(dst):
            tail = (proc.stderr or "").strip().splitlines()[-1:] or [f"exit code {proc.returncode}"]
            kind = "crashed" if proc.returncode < 0 else "exception"
            return _BonminOutcome(None, None, kind, proc.stdout, f"exit code {proc.returncode}: {tail[0][:300]}")
        with open(dst, "rb") as fh:
            res = pickle.load(fh)
    return _BonminOutcome(np.array(res["x"], dtype=float), float(res["f"]), res["status"], proc.stdout)


def _model_feasible(mm: MinlpModel, x: np.ndarray, tol: float = 1e-6) -> bool:
    """Whether ``x`` is integral and meets every row and bound (a returned incumbent, not a stray point)."""
    import casadi as ca

    if not np.all(np.isfinite(x)):
        return False
    lbx, ubx = np.array(mm.lbx), np.array(mm.ubx)
    if np.any(x < lbx - tol) or np.any(x > ubx + tol):
        return False
    d = np.array(mm.discrete)
    if np.any(np.abs(x[d] - np.round(x[d])) > 1e-4):
        return False
    g = ca.Function("g", [ca.vertcat(*mm.xs)], [ca.vertcat(*mm.rows)])
    gv = np.array(g(x), dtype=float).reshape(-1)
    return bool(np.all(gv >= np.array(mm.lbg) - tol) and np.all(gv <= np.array(mm.ubg) + tol))


def solve_minlp(
    instance: Instance,
    *,
    assignment: str = "region",
    time_limit: float | None = None,
    gap: float | None = None,
    threads: int | None = None,
    polygon: int = 32,
    stages: int | None = None,
    d_safe: bool = False,
    motion_only: bool = True,
    warm_start: StagePlan | None = None,
    cuts: bool = True,
    symmetry: bool = True,
    refine: bool = True,
    isolate: bool = True,
    solver_options: Mapping[str, Any] | None = None,
) -> SolveResult:
    """Solve the stage model of P2 with exact norms as a convex MINLP (Bonmin B-BB).

    Parameters are those of :func:`formulations.solve.solve_stage_milp` where
    they apply. ``polygon`` and ``threads`` are ignored (exact norms; one
    thread), ``d_safe`` is not modelled (the plan is repaired by the
    verifier's path if it needs to be). ``warm_start``, a stage plan that fits
    the model, gives Ipopt its starting point and Bonmin a cutoff at its
    completion time (and is offered as a candidate). ``cuts`` adds the MILP's
    valid inequalities (with ``T_low`` and the proven tour bounds in region
    mode). ``refine`` also offers the MINLP plan re-optimised by
    :func:`formulations.refine.refine` (same structure, exact norms), which
    removes the ``eps`` of the smoothed flights and the solver's tolerance.
    ``isolate`` runs Bonmin in a child Python process (default): a crash of
    the native solver then becomes a status, and a search that overruns its
    time limit (Bonmin checks it only between nodes) is killed after
    ``2 time_limit + 60`` s. ``solver_options`` are passed to Bonmin last
    (Bonmin's or Ipopt's option names, without the ``bonmin.`` prefix).

    Returns a :class:`~formulations.solve.SolveResult` whose ``upper_bound`` is
    the best verified plan's completion time and whose ``lower_bound`` is
    :func:`proven_lower_bound` when B-BB proved optimality (``inf`` when it
    proved the model infeasible), else ``None``. Solver failures and time
    limits come back as a result with a status (``optimal``, ``feasible``,
    ``infeasible``, ``no_plan``, ``error``), never an exception; bad options
    raise :class:`~seamless.errors.InputError`.
    """
    from heuristics.bound import lower_bound as t_low_bound

    if time_limit is not None and not time_limit > 0:
        raise InputError("time_limit", time_limit, "must be positive")
    if gap is not None and not 0 <= gap < 1:
        raise InputError("gap", gap, "must be in [0, 1)")
    if threads is not None and threads < 1:
        raise InputError("threads", threads, "must be at least 1")
    if assignment not in ("region", "joint"):
        raise InputError("assignment", assignment, "expected one of region, joint")
    t0 = time.perf_counter()
    S = stages if stages is not None else max(instance.num_cps, 1)
    notes: list[str] = ["norms exact (polygon ignored); single-commodity flow"]
    if threads is not None:
        notes.append("threads ignored: Bonmin B-BB runs on one thread")
    if d_safe:
        notes.append("d_safe not modelled (nonconvex); plans breaking it are repaired or not counted")
    candidates: list[Candidate] = []
    t_low = tour_bounds = None
    if assignment == "region" and cuts and instance.num_cps:
        lb = t_low_bound(instance)
        t_low, tour_bounds = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
    mm = build_minlp(instance, assignment=assignment, stages=S, motion_only=motion_only, cuts=cuts,
                     symmetry=symmetry, t_low=t_low, tour_bounds=tour_bounds)
    build_s = time.perf_counter() - t0

    best = BestPlan(instance, candidates)
    offer = best.offer

    cutoff = None
    x0, unfit = _initial_point(mm, warm_start)
    if warm_start is not None:
        if unfit is not None:
            notes.append(f"warm start from {warm_start.method} does not fit this model ({unfit}); not used")
            x0 = np.zeros(mm.num_vars)
        else:
            T_ws = warm_start.completion_time(instance)
            cutoff = T_ws + 1e-6 * max(1.0, T_ws) + 2 * ABS_GAP_S
            notes.append(f"warm-started from {warm_start.method} (T = {T_ws:.6f} s; Bonmin cutoff just above it)")
            offer(warm_start, f"warm start ({warm_start.method})")

    objective, plan, nodes = None, None, None
    t1 = time.perf_counter()
    kill_after = None if time_limit is None else 2.0 * time_limit + 60.0
    try:
        opts_b = bonmin_options(mm, time_limit=time_limit, gap=gap, cutoff=cutoff, extra=solver_options)
        out = _solve_bonmin(mm, x0, opts_b,
                            isolate=isolate, kill_after=kill_after)
    except Exception as exc:  # noqa: BLE001 - a solver failure is a result, not an exception
        msg = str(exc).strip().splitlines()
        out = _BonminOutcome(None, None, "exception", "", f"{type(exc).__name__}: {(msg or [''])[-1][:300]}")
    wall = time.perf_counter() - t1
    status_run, log, x = out.status, out.log, out.x
    if out.detail:
        notes.append(f"Bonmin {status_run}: {out.detail}")
    m_nodes = _NODES.findall(log)
    if m_nodes:
        nodes = int(m_nodes[-1][1])
    failures, _ = _nlp_failures(log)  # "suspect" INFEAS lines are nodes pruned at the cutoff: harmless
    if failures:
        notes.append(f"Ipopt failed on {failures} node NLP(s) (Bonmin log): optimality and infeasibility "
                     "claims are not trusted")
    if x is not None and _model_feasible(mm, x):
        objective = out.f * mm.time_unit
        plan = stage_plan_from_solution(mm, x, "minlp")
        if plan is None:
            notes.append("the incumbent's switched-on edges do not span at some stage; no plan read back")
    elif status_run in ("SUCCESS", "LIMIT_EXCEEDED"):
        notes.append(f"Bonmin returned {status_run} without an incumbent that meets the model")
    trusted = failures == 0
    proven = status_run == "SUCCESS" and objective is not None and trusted
    infeasible = status_run == "INFEASIBLE" and trusted
    m_best = _BEST_POSSIBLE.findall(log)
    if status_run not in ("SUCCESS", "INFEASIBLE") and m_best:
        notes.append(f"Bonmin ended with {status_run}; the last best possible bound in its log, "
                     f"{float(m_best[-1]) * mm.time_unit:.6f} s, is not certified here: lower_bound = None")
    elif status_run in ("SUCCESS", "INFEASIBLE") and not trusted:
        notes.append(f"Bonmin ended with {status_run}, but after failed node NLPs: lower_bound = None")
    offer(plan, "minlp")
    if refine and plan is not None:
        offer(_refined(instance, plan, notes), "minlp+refine")

    lower = None
    if proven:
        lower = max(0.0, proven_lower_bound(objective, gap))  # T >= 0 in any case
    elif infeasible:
        if cutoff is None:
            lower = math.inf
        else:  # nothing in the model below the cutoff, which is above the warm start's T
            lower = proven_lower_bound(warm_start.completion_time(instance), gap)
            notes.append("Bonmin found nothing below the warm start's cutoff: the warm start is optimal "
                         "up to the tolerances")
    upper = best.T if best.plan is not None else None
    gap_v = None
    if lower is not None and upper is not None and upper > 0 and math.isfinite(lower):
        gap_v = max(0.0, (upper - lower) / upper)
    if upper is not None and lower is not None and lower > upper + 1e-6 * max(1.0, upper):
        notes.append(f"WARNING: lower bound {lower:.6f} exceeds upper bound {upper:.6f}")
    if upper is not None and lower is not None:
        close = upper - lower <= max(OPTIMAL_GAP * upper, 10 * ABS_GAP_S, (gap or 0.0) * upper)
        status = "optimal" if close else "feasible"
    elif upper is not None:
        status = "feasible"
    elif lower == math.inf:
        status = "infeasible"
    elif status_run in ("exception", "crashed", "killed"):
        status = "error"
    else:
        status = "no_plan"
    run = MilpRun(
        variant="minlp", status=status_run, objective=objective,
        bound=None if lower is None else float(lower), nodes=nodes, wall_s=wall, build_s=build_s,
        stage_plan=plan, proven_optimal=proven, num_vars=mm.num_vars, num_binaries=mm.num_binaries,
        num_constraints=len(mm.rows),
    )
    opts = dict(formulation="minlp", solver=_solver_version(), algorithm="B-BB", assignment=assignment,
                time_limit=time_limit, gap=gap, threads=threads, polygon=None, stages=S, flow="single",
                d_safe=d_safe, motion_only=motion_only, cuts=cuts, symmetry=symmetry, refine=refine,
                eps_m=EPS_M, isolate=isolate, warm_start=None if warm_start is None else warm_start.method)
    return SolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best.plan,
        plan_source=best.source, runs=(run,), candidates=tuple(candidates), wall_s=time.perf_counter() - t0,
        options=opts, notes=tuple(notes),
    )


def _refined(instance: Instance, plan: StagePlan, notes: list[str]) -> StagePlan | None:
    from dataclasses import replace

    try:
        from formulations.refine import refine
    except ModuleNotFoundError:
        notes.append("minlp+refine: refinement unavailable (formulations.refine missing)")
        return None
    try:
        res = refine(instance, plan)
    except InputError as exc:
        notes.append(f"minlp+refine: not refined ({exc})")
        return None
    if not res.success:
        notes.append(f"minlp+refine: refinement failed ({res.status})")
        return None
    return replace(res.stage_plan, method="minlp+refine")


def _solver_version() -> str:
    try:
        import casadi

        return f"bonmin via casadi {casadi.__version__}"
    except ImportError:  # pragma: no cover
        return "bonmin via casadi (not installed)"
