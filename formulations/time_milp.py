r"""A time-indexed MILP of problem P1 (MODEL.md sections 5, 8; the paper's eqs. 7-16).

P2 and every stage plan synchronise the UAVs: all wait while any collects and
all fly together. P1 does not. This module discretises P1 in *time* instead:
a uniform grid of ``N`` steps of length :math:`\Delta` (``dt``), step
:math:`n` running from knot :math:`n` to knot :math:`n+1`, every UAV moving in
a straight line at constant speed during every step (so in step with the
others, which is what Proposition 1 needs).

Sets: UAVs :math:`m \in \{0..M-1\}`, nodes :math:`i \in \{0..M\}` (0 the BS,
:math:`m+1` UAV :math:`m`), knots :math:`t \in \{0..N\}`, steps
:math:`n \in \{0..N-1\}`, CPs :math:`k`, node pairs :math:`e`, directions
:math:`u_l = (\cos 2\pi l/J, \sin 2\pi l/J)`, :math:`c = \cos(\pi/J)`.

Variables: positions :math:`q_{mt} \in B` (a box); :math:`x_{mkn} \in \{0,1\}`
(UAV *m* collects CP *k* during step *n*; only the owner under ``"region"``);
:math:`w_{mk} \in \{0,1\}` (``"joint"``: *m* is the one collector of *k*);
:math:`z_n \in \{0,1\}` (the mission is still running during step *n*);
:math:`b_{et} \in \{0,1\}` (edge *e* in range at knot *t*),
:math:`a_{en} \in \{0,1\}` (edge *e* usable during step *n*) and a
single-commodity flow :math:`g`.

.. math::

    \min\ \Delta \sum_n z_n

    \textstyle\sum_n x_{mkn} \ge n_k\, w_{mk},\ n_k = \lceil T_k / \Delta \rceil,\ x_{mkn} \le w_{mk},\
        \sum_m w_{mk} = 1                                          \qquad \text{(eqs. 7, 9; data)}

    \textstyle\sum_k x_{mkn} \le z_n                               \qquad \text{(eqs. 8, 10: one CP at a time; nothing after the end)}

    q_{mt} = p_k \text{ for } t \in \{n, n+1\} \text{ where } x_{mkn} = 1    \qquad \text{(held at the CP while collecting)}

    u_l \cdot (q_{m,n+1} - q_{mn}) \le c\, V_{max} \Delta          \qquad \text{(eq. 15, inscribed J-gon)}

    u_l \cdot (q_{it} - q_{jt}) \le c\, r_e + \bar M_{el} (1 - b_{et}),\quad a_{en} \le b_{en},\ a_{en} \le b_{e,n+1}
                                                                   \qquad \text{(eqs. 11, 19-20; Prop. 1)}

    \text{flow from the BS to every UAV on edges with } a_{en} = 1 \quad \forall n    \qquad \text{(eqs. 12-13)}

    q_{mN} = q_{m0},\quad |q_{mtc} - q_{m0c}| \le (hi_c - lo_c)\, z_t\ (1 \le t < N),\quad z_n \ge z_{n+1}
                                                                   \qquad \text{(eq. 16; the end of the mission)}

**Why its plans are feasible for P1.** The speed rows are the polygon
*inscribed* in the disk of radius :math:`V_{max}\Delta`: every step is at most
:math:`V_{max}\Delta` long with the exact norm. The range rows are inscribed
polygons too, and they are *linear*: a step moves the relative position of two
UAVs (or a UAV and the BS) along a segment, and a linear inequality that holds
at both ends of a segment holds along it, so an edge with :math:`a_{en} = 1` is
within its exact range at every instant of step *n* (this is Proposition 1 in
its simplest form), and the switched-on edges of every step carry a spanning
tree. Collection is held at the CP for the whole step, and
:math:`n_k \Delta \ge T_k` (``n_k = ceil(T_k / dt - 1e-9)``: the 1e-9 keeps a
float error from adding a step to an exact multiple; the shortfall it allows is
below 1e-9 dt, far inside the verifier's 1e-6 s). So every integer-feasible
point is a P1 plan with completion time :math:`\Delta \sum_n z_n`; its optimum
is an **upper bound** on P1's optimum (for the chosen assignment), never a
lower bound. The solver's dual bound bounds only this grid model, not P1. The
one valid lower bound on P1 known here is ``T_low`` of eq. (28) (MODEL.md
section 7; it ignores the backhaul, so it holds for P1 in region mode): it is
reported as ``lower_bound`` in region mode, and ``lower_bound`` is ``None`` in
joint mode. :math:`d_{safe}` is modelled as a restriction as well (see
:func:`separation_along_steps`), so a plan the model admits keeps it along the
steps where the rows are present.

**Horizon.** ``N`` is the length in steps of a grid-feasible plan built from a
stage plan (:func:`grid_from_stage_plan`: every hover rounded up to whole steps,
every transition split into equal steps inside the speed rows (:math:`c V_{max} \Delta (1 - 10^{-4})`),
accepted only if its ranges satisfy the inscribed polygons at every stage).
That plan is feasible for the model with ``N`` steps, so the grid optimum needs
at most ``N`` steps and the horizon loses nothing; the same plan, completed by
an LP with its binaries fixed (:func:`_complete_start`), is HiGHS's first
incumbent. The stage plans tried are PMTP on a copy of the instance whose
ranges are shrunk to :math:`c\,r - 0.01` m (so that its stages keep the
inscribed ranges), then PMTP and CSTP as they are, then a warm start given by
the caller; the shortest grid plan is kept.

**Margins.** The range rows are written ``ROW_MARGIN`` = 5 cm inside the
polygons (:math:`c\,r_e - 0.05`), the speed rows a relative 1e-4 inside
(:math:`c V_{max}\Delta (1 - 10^{-4})`, 1.5 cm at 30 m/s and 5 s; relative, so that a
step cut in halves keeps it exactly), and the separation rows 10 cm outside
:math:`d_{safe}`. A collection binary may be
fractional by HiGHS's integrality tolerance (1e-6), which the big-M rows turn
into up to about a centimetre of position error; the read-back snaps every
collector onto its CP, and the margins keep the snapped plan inside the exact
rows (so it passes the verifier and can seed a finer grid).

**Refinement** (:func:`retime`): with the waypoints fixed, the steps are
re-timed by a small LP with exact norms,
:math:`\min \sum_n \delta_n` s.t. :math:`\delta_n \ge \max_m \|q_{m,n+1} - q_{mn}\| / V_{max}`
and :math:`\sum_{n \in N_k} \delta_n \ge T_k`. Every UAV still covers the same
segment during step *n* (only its speed changes, and all UAVs still start and
end the step together), so the relative paths, hence ranges (Prop. 1) and
:math:`d_{safe}`, are unchanged; speed and data hold by the LP's rows. It
removes the grid's rounding of hovers and flights, not that of the waypoints.

Every plan goes through the verifier (:mod:`seamless.verify`); a plan that
breaks :math:`d_{safe}` along a step is repaired by re-solving with the
separation rows of :func:`separation_along_steps` on the offending pairs and
steps (``sep_rounds`` times at most), or reported as not counted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.factory import SolverFactory
from pyomo.contrib.solver.common.results import TerminationCondition

from formulations.solve import (OPTIMAL_GAP, Candidate, MilpRun, SolveResult, _tree_from, highs_threads,
                                push_mip_start)
from formulations.stage_milp import position_box
from heuristics.base import PlanningError
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import Collection, Plan, StagePlan, Trajectory, tree_paths
from seamless.verify import DIST_TOL, verify

__all__ = [
    "TimeMilpOptions",
    "GridPlan",
    "TimeModel",
    "TimeSolveResult",
    "hover_steps",
    "grid_from_stage_plan",
    "build_time_milp",
    "retime",
    "refine_exact",
    "subdivide",
    "solve_time_milp",
]

MAX_STEPS = 20000  # a horizon longer than this is refused (dt far too small for the instance)
ROW_MARGIN = 0.05  # m inside every range row (module docstring, *Margins*)
SPEED_MARGIN = 1e-4  # relative, inside every speed row: c V_max dt (1 - 1e-4); halves exactly when dt does
SHRINK_MARGIN = 0.1  # m below c r for the PMTP run that seeds the horizon
SEP_MARGIN = 0.1  # m beyond d_safe in the separation rows


# -- options and data -----------------------------------------------------------------
@dataclass(frozen=True)
class TimeMilpOptions:
    """How the time-indexed MILP is built.

    Attributes
    ----------
    dt
        Step length (s), positive.
    assignment
        ``"region"`` (every CP by its owner, eq. 18) or ``"joint"``.
    polygon
        ``J``, directions of the inscribed polygons (at least 3).
    horizon
        Number of steps ``N``; ``None``: from a grid-feasible plan (module docstring).
    d_safe
        Model ``d_safe`` along every step for every pair from the start
        (otherwise only where the verifier found it broken).
    sep_polygon
        Directions of the separation disjunction (at least 3).
    symmetry
        Add the symmetry breaking of :func:`break_symmetry`.
    cuts
        Add the valid inequalities of :func:`add_valid_cuts`.
    tour_bounds
        Proven lower bounds on every UAV's closed tour (region mode), or ``None``.
    """

    dt: float
    assignment: str = "region"
    polygon: int = 32
    horizon: int | None = None
    d_safe: bool = False
    sep_polygon: int = 8
    symmetry: bool = True
    cuts: bool = True
    tour_bounds: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.dt, bool) or not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise InputError("dt", self.dt, "the step length must be a positive number of seconds")
        if self.assignment not in ("region", "joint"):
            raise InputError("assignment", self.assignment, "expected one of region, joint")
        if not isinstance(self.polygon, int) or self.polygon < 3:
            raise InputError("polygon", self.polygon, "a polygon needs at least 3 directions")
        if not isinstance(self.sep_polygon, int) or self.sep_polygon < 3:
            raise InputError("sep_polygon", self.sep_polygon, "a polygon needs at least 3 directions")
        if self.horizon is not None and (not isinstance(self.horizon, int) or self.horizon < 1):
            raise InputError("horizon", self.horizon, "at least one step is needed")

    @property
    def shrink(self) -> float:
        """``c = cos(pi / J)``: the inscribed polygon's apothem over its circumradius."""
        return math.cos(math.pi / self.polygon)


@dataclass(frozen=True)
class GridPlan:
    """A solution of the grid model.

    Attributes
    ----------
    q
        Knot positions ``(L + 1, M, 2)``; ``q[L] == q[0]``.
    collect
        ``(L, M)`` integer array: the CP UAV *m* collects during step *n*, or -1.
    trees
        One spanning tree per step (edges ``(i, j)``, node 0 the BS), or ``None``.
    dt
        Step length (s).
    source
        What made it.
    """

    q: np.ndarray
    collect: np.ndarray
    trees: tuple[tuple[tuple[int, int], ...], ...] | None
    dt: float
    source: str

    @property
    def num_steps(self) -> int:
        return int(self.collect.shape[0])

    @property
    def completion_time(self) -> float:
        return self.num_steps * self.dt

    def to_plan(self, instance: Instance, durations: np.ndarray | None = None,
                method: str | None = None, assignment: str = "region") -> Plan:
        """The timed plan (MODEL.md section 5); ``durations`` default ``dt`` per step."""
        L, M = self.collect.shape if self.collect.size else (0, instance.num_uavs)
        d = np.full(L, self.dt) if durations is None else np.asarray(durations, float)
        t = np.concatenate([[0.0], np.cumsum(d)])
        keep = [0] + [n + 1 for n in range(L) if d[n] > 0]  # drop zero-length steps (no one moves in them)
        if keep[-1] != L:
            keep[-1] = L
        if len(keep) == 1:
            keep.append(L)
        T = float(t[-1])
        uavs = tuple(Trajectory(t[keep], self.q[keep, m, :]) for m in range(M))
        collect: list[Collection] = []
        for m in range(M):
            n = 0
            while n < L:
                k = int(self.collect[n, m])
                if k < 0:
                    n += 1
                    continue
                n0 = n
                while n < L and int(self.collect[n, m]) == k:
                    n += 1
                if t[n] > t[n0]:
                    collect.append(Collection(m, k, float(t[n0]), float(t[n])))
        collect.sort(key=lambda c: (c.start, c.uav))
        return Plan(uavs=uavs, collect=tuple(collect), completion_time=T, method=method or self.source,
                    assignment=assignment, extra={"dt": self.dt, "steps": L})


def hover_steps(instance: Instance, dt: float) -> np.ndarray:
    """``n_k = ceil(T_k / dt - 1e-9)``: whole steps that cover every CP's hover (module docstring)."""
    return np.array([max(0, math.ceil(h / dt - 1e-9)) for h in instance.hover], dtype=int)


def _directions(J: int) -> np.ndarray:
    t = 2 * math.pi * np.arange(J) / J
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def _polygon_ok(v: np.ndarray, radius: float, J: int, tol: float = 1e-7) -> bool:
    """``u_l . v <= cos(pi/J) radius - ROW_MARGIN`` for every direction (the model's range rows)."""
    return bool(np.max(_directions(J) @ v) <= math.cos(math.pi / J) * radius - ROW_MARGIN + tol)


def grid_from_stage_plan(instance: Instance, plan: StagePlan, dt: float, polygon: int = 32,
                         tol: float = 1e-7) -> GridPlan | None:
    """A grid-feasible plan made from a stage plan, or ``None`` where it does not fit.

    Every stage becomes ``max n_k`` hover steps over its served CPs (each served
    UAV collects its CP in the first ``n_k`` of them); every transition becomes
    ``ceil(f_s / (c dt (1 - SPEED_MARGIN)) - 1e-9)`` equal steps along the
    straight flights (each inside the model's speed rows).
    The transition's tree is used for its steps and for the stage's hover. The
    plan fits when every tree edge satisfies the inscribed range polygon at
    both stages (to ``tol`` m); by linearity it then does at every knot in between.
    """
    M, J = instance.num_uavs, polygon
    c = math.cos(math.pi / J)
    nk = hover_steps(instance, dt)
    stages = plan.stages
    S = len(stages)
    bs = np.asarray(instance.bs, float)
    knots: list[np.ndarray] = []
    coll: list[np.ndarray] = []
    trees: list[tuple[tuple[int, int], ...]] = []
    for s, st in enumerate(stages):
        nxt = stages[(s + 1) % S]
        tree = tuple(tuple(sorted(e)) for e in st.tree)
        for xy in (st.xy, nxt.xy):
            for i, j in tree:
                pi = bs if i == 0 else xy[i - 1]
                pj = bs if j == 0 else xy[j - 1]
                if not _polygon_ok(pj - pi, instance.range_between(i, j), J, tol):
                    return None
        for m, k in st.serve:
            if np.linalg.norm(st.xy[m] - instance.cp_xy[k]) > DIST_TOL:
                return None
        h = max((int(nk[k]) for _, k in st.serve), default=0)
        for n in range(h):
            row = np.full(M, -1, dtype=int)
            for m, k in st.serve:
                if n < nk[k]:
                    row[m] = k
            knots.append(np.array(st.xy, float))
            coll.append(row)
            trees.append(tree)
        dist = float(np.max(np.linalg.norm(nxt.xy - st.xy, axis=1))) if M else 0.0
        nf = math.ceil(dist / (c * instance.v_max * dt * (1 - SPEED_MARGIN)) - 1e-9) if dist > 1e-9 else 0
        for n in range(nf):
            knots.append((1 - n / nf) * st.xy + (n / nf) * nxt.xy)
            coll.append(np.full(M, -1, dtype=int))
            trees.append(tree)
    if not coll:  # nothing to do at all: one static step
        knots.append(np.array(stages[0].xy, float))
        coll.append(np.full(M, -1, dtype=int))
        trees.append(tuple(tuple(sorted(e)) for e in stages[0].tree))
    knots.append(np.array(stages[0].xy, float))
    q = np.stack(knots)
    return GridPlan(q=q, collect=np.stack(coll), trees=tuple(trees), dt=dt, source=f"grid({plan.method})")


def subdivide(g: GridPlan, dt: float) -> GridPlan | None:
    """The same plan on a grid ``j`` times finer (``g.dt = j dt``, ``j`` an integer), or ``None``.

    Every step becomes ``j`` equal steps along the same segments: the speed
    polygon holds for each (``1/j`` of a step that kept it), the range rows at
    the new knots hold by linearity, a collecting UAV stays at its CP, and a
    CP collected in ``n'`` coarse steps gets ``j n' >= ceil(T_k / dt)`` fine
    ones. So a coarse grid plan is a fine grid plan, and the fine grid's
    optimum is never worse than the coarse one's when ``dt`` divides it.
    """
    j = g.dt / dt
    if abs(j - round(j)) > 1e-9 or round(j) < 1:
        return None
    j = int(round(j))
    L = g.num_steps
    q = [(1 - i / j) * g.q[n] + (i / j) * g.q[n + 1] for n in range(L) for i in range(j)] + [g.q[L]]
    collect = np.repeat(g.collect, j, axis=0)
    trees = None if g.trees is None else tuple(t for t in g.trees for _ in range(j))
    return GridPlan(q=np.stack(q), collect=collect, trees=trees, dt=dt, source=f"{g.source}/{j}")


# -- the model ---------------------------------------------------------------------------
@dataclass
class TimeModel:
    """A built time-indexed model with what is needed to read a plan back."""

    model: pyo.ConcreteModel
    instance: Instance
    options: TimeMilpOptions
    num_steps: int
    pairs: list[tuple[int, int]]  # allowed (m, k)
    edges: list[tuple[int, int]]
    box: tuple[np.ndarray, np.ndarray]
    n_k: np.ndarray
    notes: list[str] = field(default_factory=list)
    sep_vars: dict = field(default_factory=dict)  # (a, b, step) -> the separation binaries


def add_variables(tm: TimeModel) -> None:
    """Decision variables (module docstring): positions, collection, end of mission, edges, flows."""
    m_, inst, N = tm.model, tm.instance, tm.num_steps
    M = inst.num_uavs
    lo, hi = tm.box
    m_.U = pyo.RangeSet(0, M - 1)
    m_.T = pyo.RangeSet(0, N)  # knots
    m_.N = pyo.RangeSet(0, N - 1)  # steps
    m_.C = pyo.Set(initialize=[0, 1])
    m_.Y = pyo.Set(initialize=tm.pairs, dimen=2)
    m_.E = pyo.Set(initialize=tm.edges, dimen=2)
    m_.q = pyo.Var(m_.U, m_.T, m_.C, bounds=lambda _, m, t, c: (float(lo[c]), float(hi[c])))
    m_.x = pyo.Var(m_.Y, m_.N, domain=pyo.Binary)
    m_.z = pyo.Var(m_.N, domain=pyo.Binary)
    m_.b = pyo.Var(m_.E, m_.T, domain=pyo.Binary)
    m_.a = pyo.Var(m_.E, m_.N, domain=pyo.Binary)
    if tm.options.assignment == "joint":
        m_.w = pyo.Var(m_.Y, domain=pyo.Binary)


def each_cp_collected_long_enough(tm: TimeModel) -> None:
    r"""Every CP is collected for :math:`n_k` steps by one UAV (eqs. 7, 9; MODEL.md section 5, item 2).

    Region: :math:`\sum_n x_{o(k) k n} \ge n_k` for the owner :math:`o(k)`.
    Joint: :math:`\sum_m w_{mk} = 1`, :math:`x_{mkn} \le w_{mk}`,
    :math:`\sum_n x_{mkn} \ge n_k w_{mk}`, so the steps of one CP are all by
    one UAV. Steps need not be consecutive (a CP may be collected in several
    intervals, MODEL.md section 5). A CP with :math:`T_k = 0` needs none.
    """
    m_, nk = tm.model, tm.n_k
    K = tm.instance.num_cps
    ms = {k: [m for (m, kk) in tm.pairs if kk == k] for k in range(K)}
    if tm.options.assignment == "region":
        m_.data = pyo.Constraint(range(K), rule=lambda _, k: sum(m_.x[m, k, n] for m in ms[k] for n in m_.N) >= int(nk[k])
                                 if nk[k] > 0 else pyo.Constraint.Skip)
    else:
        m_.one_collector = pyo.Constraint(range(K), rule=lambda _, k: sum(m_.w[m, k] for m in ms[k]) == 1)
        m_.collector_only = pyo.Constraint(m_.Y, m_.N, rule=lambda _, m, k, n: m_.x[m, k, n] <= m_.w[m, k])
        m_.data = pyo.Constraint(m_.Y, rule=lambda _, m, k: sum(m_.x[m, k, n] for n in m_.N) >= int(nk[k]) * m_.w[m, k]
                                 if nk[k] > 0 else pyo.Constraint.Skip)


def one_cp_at_a_time_while_running(tm: TimeModel) -> None:
    r"""A UAV collects at most one CP per step, and none after the mission ends (eqs. 8, 10).

    :math:`\sum_k x_{mkn} \le z_n`: one row does both.
    """
    m_ = tm.model
    ks = {m: [k for (mm, k) in tm.pairs if mm == m] for m in range(tm.instance.num_uavs)}
    m_.one_at_a_time = pyo.Constraint(
        m_.U, m_.N, rule=lambda _, m, n: sum(m_.x[m, k, n] for k in ks[m]) <= m_.z[n] if ks[m] else pyo.Constraint.Skip
    )


def held_at_cp_while_collecting(tm: TimeModel) -> None:
    r"""A UAV that collects CP *k* during step *n* is at :math:`p_k` at both of its knots.

    Hence it stays there for the whole step (it moves linearly between the
    knots), as MODEL.md section 5, item 2 requires. Written per UAV, knot end
    and coordinate with the collection binaries aggregated (at most one is 1):
    :math:`lo_c + \sum_k (p_{kc} - lo_c) x_{mkn} \le q_{mtc} \le hi_c - \sum_k (hi_c - p_{kc}) x_{mkn}`,
    exact when ``x`` is integral and never looser than one big-M row per CP.
    """
    m_, inst = tm.model, tm.instance
    xy = inst.cp_xy
    lo, hi = tm.box
    ks = {m: [k for (mm, k) in tm.pairs if mm == m] for m in range(inst.num_uavs)}
    m_.End = pyo.Set(initialize=[0, 1])

    def up(_, m, n, e, c):
        if not ks[m]:
            return pyo.Constraint.Skip
        return m_.q[m, n + e, c] <= float(hi[c]) - sum(float(hi[c] - xy[k, c]) * m_.x[m, k, n] for k in ks[m])

    def down(_, m, n, e, c):
        if not ks[m]:
            return pyo.Constraint.Skip
        return m_.q[m, n + e, c] >= float(lo[c]) + sum(float(xy[k, c] - lo[c]) * m_.x[m, k, n] for k in ks[m])

    m_.held_hi = pyo.Constraint(m_.U, m_.N, m_.End, m_.C, rule=up)
    m_.held_lo = pyo.Constraint(m_.U, m_.N, m_.End, m_.C, rule=down)


def step_within_speed(tm: TimeModel) -> None:
    r"""Every step is at most :math:`V_{max}\,\Delta` long (eq. 15), by the inscribed J-gon.

    :math:`u_l \cdot (q_{m,n+1} - q_{mn}) \le \cos(\pi/J)\, V_{max} \Delta` for every
    direction (MODEL.md section 8), times ``1 - SPEED_MARGIN``: it implies the exact norm bound.
    """
    m_, inst = tm.model, tm.instance
    U = _directions(tm.options.polygon)
    cap = tm.options.shrink * inst.v_max * tm.options.dt * (1 - SPEED_MARGIN)
    m_.L = pyo.RangeSet(0, len(U) - 1)
    m_.speed = pyo.Constraint(
        m_.U, m_.N, m_.L,
        rule=lambda _, m, n, l: float(U[l, 0]) * (m_.q[m, n + 1, 0] - m_.q[m, n, 0])
        + float(U[l, 1]) * (m_.q[m, n + 1, 1] - m_.q[m, n, 1]) <= cap,
    )


def _node(tm: TimeModel, i: int, t: int, c: int):
    return float(tm.instance.bs[c]) if i == 0 else tm.model.q[i - 1, t, c]


def edge_in_range_at_both_ends(tm: TimeModel) -> None:
    r"""An edge usable during step *n* is in range at knots *n* and *n+1* (eqs. 11, 19-20; Prop. 1).

    :math:`u_l \cdot (q_{it} - q_{jt}) \le c\, r_e + \bar M_{el} (1 - b_{et})` per
    knot (the inscribed J-gon, so :math:`b_{et} = 1` implies the exact range),
    and :math:`a_{en} \le b_{en}`, :math:`a_{en} \le b_{e,n+1}`. The rows are
    linear in the relative position, which moves along a segment during a
    step, so they hold throughout it. The big-M is the exact maximum of the
    left side over the box less :math:`c\,r_e` (as in the stage MILP); no row
    where it is not positive. One ``b`` per knot serves both adjacent steps,
    halving the range rows against one set per step and end.
    """
    m_, inst, N = tm.model, tm.instance, tm.num_steps
    U = _directions(tm.options.polygon)
    c = tm.options.shrink
    lo, hi = tm.box
    bs = np.asarray(inst.bs, float)
    span = hi - lo

    def big_m(i: int, l: int) -> float:
        u = U[l]
        if i == 0:
            return float(sum(max(u[d] * (bs[d] - lo[d]), u[d] * (bs[d] - hi[d])) for d in range(2)))
        return float(abs(u[0]) * span[0] + abs(u[1]) * span[1])

    rows = []
    for (i, j) in tm.edges:
        r = inst.range_between(i, j)
        for l in range(len(U)):
            rr = c * r - ROW_MARGIN
            bm = big_m(i, l) - rr
            if bm > 0:
                rows.append((i, j, l, rr, bm))
    m_.R = pyo.RangeSet(0, len(rows) - 1) if rows else pyo.Set(initialize=[])

    def rule(_, nr, t):
        i, j, l, rr, bm = rows[nr]
        u = U[l]
        lhs = u[0] * (_node(tm, i, t, 0) - _node(tm, j, t, 0)) + u[1] * (_node(tm, i, t, 1) - _node(tm, j, t, 1))
        return lhs <= rr + bm * (1 - m_.b[(i, j), t])

    m_.in_range = pyo.Constraint(m_.R, m_.T, rule=rule)
    m_.on_start = pyo.Constraint(m_.E, m_.N, rule=lambda _, i, j, n: m_.a[(i, j), n] <= m_.b[(i, j), n])
    m_.on_end = pyo.Constraint(m_.E, m_.N, rule=lambda _, i, j, n: m_.a[(i, j), n] <= m_.b[(i, j), n + 1])


def backhaul_tree_as_flow(tm: TimeModel) -> None:
    """Every step's usable edges connect every UAV to the BS (eqs. 12-13), single-commodity flow.

    The BS sends ``M`` units, every UAV keeps one, an arc carries at most ``M``
    where its edge is usable. Some spanning tree of usable edges then exists,
    which is all connectivity needs (MODEL.md section 8).
    """
    m_, inst = tm.model, tm.instance
    M = inst.num_uavs
    arcs = list(tm.edges) + [(j, i) for (i, j) in tm.edges]
    m_.A = pyo.Set(initialize=arcs, dimen=2)
    edge = lambda i, j: (min(i, j), max(i, j))  # noqa: E731
    m_.g = pyo.Var(m_.A, m_.N, bounds=(0.0, float(M)))
    m_.g_cap = pyo.Constraint(m_.A, m_.N, rule=lambda _, i, j, n: m_.g[i, j, n] <= M * m_.a[edge(i, j), n])
    out_arcs = {v: [(i, j) for (i, j) in arcs if i == v] for v in range(M + 1)}
    in_arcs = {v: [(i, j) for (i, j) in arcs if j == v] for v in range(M + 1)}

    def balance(_, v, n):
        return (sum(m_.g[i, j, n] for (i, j) in out_arcs[v]) - sum(m_.g[i, j, n] for (i, j) in in_arcs[v])
                == (M if v == 0 else -1))

    m_.g_balance = pyo.Constraint(pyo.RangeSet(1, M), m_.N, rule=balance)  # the BS's row is their sum
    m_.tree_size = pyo.Constraint(m_.N, rule=lambda _, n: sum(m_.a[e, n] for e in m_.E) >= M)


def closed_tours_and_end(tm: TimeModel) -> None:
    r"""Closed tours (eq. 16) and the end of the mission.

    :math:`q_{mN} = q_{m0}`; :math:`z_n \ge z_{n+1}`; a knot :math:`t \ge 1` is
    at the start unless the mission still runs in step *t*:
    :math:`|q_{mtc} - q_{m0c}| \le (hi_c - lo_c) z_t`. With
    :math:`L = \sum_n z_n`, knots :math:`L..N` are all the start, so steps
    :math:`L..N-1` neither move nor collect (:func:`one_cp_at_a_time_while_running`)
    and the plan truncated at knot *L* is closed, with completion time
    :math:`L\Delta`. Step *L-1* ends at the start, so the last flight home is
    counted. The trees of the idle steps hold because the UAVs stand where
    they stood at knot 0, which step 0's tree connects.
    """
    m_, N = tm.model, tm.num_steps
    lo, hi = tm.box
    m_.closed = pyo.Constraint(m_.U, m_.C, rule=lambda _, m, c: m_.q[m, N, c] == m_.q[m, 0, c])
    if N > 1:
        m_.z_monotone = pyo.Constraint(pyo.RangeSet(0, N - 2), rule=lambda _, n: m_.z[n] >= m_.z[n + 1])
        inner = pyo.RangeSet(1, N - 1)
        m_.Sign = pyo.Set(initialize=[1, -1])
        m_.home = pyo.Constraint(
            m_.U, inner, m_.C, m_.Sign,
            rule=lambda _, m, t, c, sg: sg * (m_.q[m, t, c] - m_.q[m, 0, c]) <= float(hi[c] - lo[c]) * m_.z[t],
        )


def separation_along_steps(tm: TimeModel, pairs_steps: set[tuple[int, int, int]]) -> int:
    r"""UAVs *a*, *b* at least :math:`d_{safe}` apart throughout step *n* (eq. 14), for the given triples.

    A disjunction over ``sep_polygon`` directions: some :math:`u_l` has
    :math:`u_l \cdot (q_{a t} - q_{b t}) \ge d_{safe} + 0.01` at both knots
    :math:`t = n, n+1`. Being linear, it then holds along the step, and
    :math:`u_l \cdot v \ge d` implies :math:`\|v\| \ge d`: a restriction, exact-safe
    in continuous time. Big-M :math:`d + \sum_c |u_{lc}| (hi_c - lo_c)`, the
    worst case over the box. Rows are added to an existing model (lazily, where
    the verifier found the separation broken); returns how many triples are new.
    """
    m_, inst = tm.model, tm.instance
    if inst.d_safe <= 0:
        return 0
    U = _directions(tm.options.sep_polygon)
    d = inst.d_safe + SEP_MARGIN
    lo, hi = tm.box
    span = hi - lo
    if not hasattr(m_, "sep_rows"):
        m_.sep_rows = pyo.ConstraintList()
        m_.sep = pyo.VarList(domain=pyo.Binary)
        tm.sep_vars = {}
    new = 0
    for (a, b, n) in sorted(pairs_steps):
        if (a, b, n) in tm.sep_vars:
            continue
        v = [m_.sep.add() for _ in range(len(U))]
        tm.sep_vars[(a, b, n)] = v
        new += 1
        m_.sep_rows.add(sum(v) >= 1)
        for l in range(len(U)):
            u = U[l]
            bm = d + abs(u[0]) * span[0] + abs(u[1]) * span[1]
            for t in (n, n + 1):
                lhs = float(u[0]) * (m_.q[a, t, 0] - m_.q[b, t, 0]) + float(u[1]) * (m_.q[a, t, 1] - m_.q[b, t, 1])
                m_.sep_rows.add(lhs >= d - bm * (1 - v[l]))
    return new


def break_symmetry(tm: TimeModel) -> None:
    """Valid symmetry breaking; each keeps an optimal plan of the grid model.

    - *Rotation*: the active steps ``0..L-1`` form a cycle (knot ``L`` is knot
      0); rotating them by whole steps keeps every row (positions, trees and
      collections move with their steps; a collection cut in two by the wrap
      is allowed, MODEL.md section 5), so the CP ``k*`` with the longest hover
      may be collected during step 0.
    - *UAV labels* (``"joint"`` only): relabelling UAVs maps plans to plans of
      the same length, so UAV 0 may be that collector.
    """
    m_, inst = tm.model, tm.instance
    if inst.num_cps == 0 or int(tm.n_k.max()) == 0:
        return
    k0 = int(np.argmax(tm.n_k))
    if tm.options.assignment == "joint":
        m_.sym_label = pyo.Constraint(expr=m_.x[0, k0, 0] == 1)
    else:
        m_.sym_rotation = pyo.Constraint(expr=m_.x[inst.cps[k0].uav, k0, 0] == 1)


def add_valid_cuts(tm: TimeModel) -> None:
    r"""Valid inequalities for the grid model, on :math:`L = \sum_n z_n`.

    - :math:`L \ge \max_k n_k` and :math:`L \ge \lceil \sum_k n_k / M \rceil`: a UAV
      collects one CP per step.
    - Region: :math:`L \ge \sum_{k \in C_m} n_k + \lceil TSP_m / (V_{max}\Delta) \rceil`:
      UAV *m* stands still in its collecting steps and flies at most
      :math:`V_{max}\Delta` in every other, and its closed path through its CPs
      is no shorter than the proven tour bound :math:`TSP_m`. The grid analogue
      of eq. (28); both sides are integers, hence the ceilings.
    """
    m_, inst, nk = tm.model, tm.instance, tm.n_k
    if inst.num_cps == 0:
        return
    Lsum = sum(m_.z[n] for n in m_.N)
    rhs = [int(nk.max()), math.ceil(int(nk.sum()) / inst.num_uavs)]
    if tm.options.assignment == "region":
        for m in range(inst.num_uavs):
            own = int(sum(nk[k] for k in inst.cps_of(m)))
            tb = tm.options.tour_bounds[m] if tm.options.tour_bounds is not None else 0.0
            fly = math.ceil(tb / (inst.v_max * tm.options.dt) - 1e-9) if tb > 0 else 0
            rhs.append(own + fly)
    m_.cut_length = pyo.Constraint(expr=Lsum >= max(rhs))


def build_time_milp(instance: Instance, options: TimeMilpOptions, num_steps: int) -> TimeModel:
    """Build the time-indexed MILP of P1 with ``num_steps`` steps (module docstring)."""
    if num_steps < 1:
        raise InputError("horizon", num_steps, "at least one step is needed")
    if num_steps > MAX_STEPS:
        raise InputError("dt", options.dt, f"{num_steps} steps > {MAX_STEPS}: the step is too short for this instance")
    K, M = instance.num_cps, instance.num_uavs
    if options.assignment == "region":
        pairs = [(cp.uav, k) for k, cp in enumerate(instance.cps)]
    else:
        pairs = [(m, k) for k in range(K) for m in range(M)]
    tm = TimeModel(
        model=pyo.ConcreteModel(name=f"p1-time-{instance.name}"),
        instance=instance, options=options, num_steps=num_steps, pairs=pairs,
        edges=[(i, j) for i in range(M + 1) for j in range(i + 1, M + 1)],
        box=position_box(instance, options.d_safe), n_k=hover_steps(instance, options.dt),
    )
    if options.d_safe:
        tm.notes.append(f"positions restricted to the box widened by M d_safe = {M * instance.d_safe} m")
    add_variables(tm)
    each_cp_collected_long_enough(tm)
    one_cp_at_a_time_while_running(tm)
    held_at_cp_while_collecting(tm)
    step_within_speed(tm)
    edge_in_range_at_both_ends(tm)
    backhaul_tree_as_flow(tm)
    closed_tours_and_end(tm)
    if options.d_safe:
        separation_along_steps(tm, {(a, b, n) for a in range(M) for b in range(a + 1, M) for n in range(num_steps)})
    if options.symmetry:
        break_symmetry(tm)
    if options.cuts:
        add_valid_cuts(tm)
    m_ = tm.model
    m_.obj = pyo.Objective(expr=options.dt * sum(m_.z[n] for n in m_.N), sense=pyo.minimize)
    return tm


# -- warm start and read-back -----------------------------------------------------------
def grid_from_model(tm: TimeModel) -> GridPlan | None:
    """The loaded solution, truncated at the end of the mission; collectors snapped onto their CPs."""
    m_, inst, N = tm.model, tm.instance, tm.num_steps
    M = inst.num_uavs
    L = int(round(sum(pyo.value(m_.z[n]) for n in range(N))))
    L = max(L, 1)
    q = np.array([[[pyo.value(m_.q[m, t, c]) for c in range(2)] for m in range(M)] for t in range(L + 1)])
    q[L] = q[0]
    coll = np.full((L, M), -1, dtype=int)
    for (m, k) in tm.pairs:
        for n in range(L):
            if pyo.value(m_.x[m, k, n]) > 0.5:
                coll[n, m] = k
    for n in range(L):
        for m in range(M):
            k = coll[n, m]
            if k >= 0:
                q[n, m] = inst.cp_xy[k]
                q[n + 1, m] = inst.cp_xy[k]
    q[L] = q[0]  # again, in case knot 0 was snapped through knot L
    trees = []
    for n in range(L):
        tr = _tree_from([e for e in tm.edges if pyo.value(m_.a[e, n]) > 0.5], M)
        if tr is None:
            return None
        trees.append(tr)
    return GridPlan(q=q, collect=coll, trees=tuple(trees), dt=tm.options.dt, source="time-milp")


def _set_start(tm: TimeModel, g: GridPlan) -> bool:
    """Put a grid plan into the variables (rotated for the symmetry breaking; idle steps after its end)."""
    m_, inst, N = tm.model, tm.instance, tm.num_steps
    M = inst.num_uavs
    L = g.num_steps
    if L > N or g.trees is None:
        return False
    for v in m_.component_data_objects(pyo.Var):
        v.set_value(0.0, skip_validation=True)
    # the symmetry breaking wants k* collected in step 0: rotate the plan
    if tm.options.symmetry and inst.num_cps and int(tm.n_k.max()) > 0:
        k0 = int(np.argmax(tm.n_k))
        first = next((n for n in range(L) if k0 in g.collect[n]), None)
        if first is None:
            return False
        order = [(first + i) % L for i in range(L)]
        q = np.concatenate([g.q[order], g.q[[first]]])
        coll = g.collect[order]
        trees = [g.trees[n] for n in order]
        who = int(np.flatnonzero(coll[0] == k0)[0])
        if tm.options.assignment == "joint" and who != 0:  # relabel: UAV `who` becomes UAV 0
            perm = list(range(M))
            perm[0], perm[who] = who, 0
            q, coll = q[:, perm, :], coll[:, perm]
            relabel = {perm[i] + 1: i + 1 for i in range(M)} | {0: 0}
            trees = [tuple(tuple(sorted((relabel[i], relabel[j]))) for i, j in tr) for tr in trees]
    else:
        q, coll, trees = g.q, g.collect, list(g.trees)
    for t in range(N + 1):
        src = q[min(t, L)]
        for m in range(M):
            for c in range(2):
                m_.q[m, t, c].set_value(float(src[m, c]), skip_validation=True)
    for n in range(N):
        m_.z[n].set_value(1.0 if n < L else 0.0)
        for m in range(M):
            k = int(coll[n, m]) if n < L else -1
            if k >= 0:
                if (m, k) not in m_.Y:
                    return False
                m_.x[m, k, n].set_value(1.0)
        tree = {tuple(sorted(e)) for e in (trees[n] if n < L else trees[0])}  # BFS trees list (parent, child)
        for e in tm.edges:
            m_.a[e, n].set_value(1.0 if e in tree else 0.0)
        paths = tree_paths(tree, M)
        if paths is None:
            return False
        for path in paths:
            for p, v in path:
                m_.g[p, v, n].set_value(pyo.value(m_.g[p, v, n]) + 1.0)
    for e in tm.edges:
        for t in range(N + 1):
            on = (t < N and pyo.value(m_.a[e, t]) > 0.5) or (t > 0 and pyo.value(m_.a[e, t - 1]) > 0.5)
            m_.b[e, t].set_value(1.0 if on else 0.0)
    if tm.options.assignment == "joint":
        for (m, k) in tm.pairs:
            m_.w[m, k].set_value(1.0 if any(coll[n, m] == k for n in range(L)) else 0.0)
    if tm.sep_vars:
        return _set_sep_start(tm)
    return True


def _set_sep_start(tm: TimeModel) -> bool:
    m_ = tm.model
    U = _directions(tm.options.sep_polygon)
    d = tm.instance.d_safe + SEP_MARGIN
    for (a, b, n), sv in tm.sep_vars.items():
        ok = False
        for l in range(len(U)):
            vals = [sum(float(U[l, c]) * (pyo.value(m_.q[a, t, c]) - pyo.value(m_.q[b, t, c])) for c in range(2))
                    for t in (n, n + 1)]
            hit = not ok and min(vals) >= d
            sv[l].set_value(1.0 if hit else 0.0)
            ok = ok or hit
        if not ok:
            return False
    return True


def _complete_start(tm: TimeModel, time_limit: float = 30.0) -> bool:
    """Make the values set by :func:`_set_start` an exactly feasible point, or say it cannot.

    A grid plan read back from an earlier solve satisfies its rows only to
    HiGHS's tolerances (a binary at ``1 - 1e-6`` times a big-M of ``1e4`` m is a
    centimetre), and HiGHS rejects a MIP start that breaks a row by more than
    its feasibility tolerance. So the binaries are fixed at their (rounded)
    values and the LP in the continuous variables is solved; its solution
    (positions, flows) completes the start. ``False`` if that LP has no solution.
    """
    m_ = tm.model
    fixed = []
    for v in m_.component_data_objects(pyo.Var):
        if v.is_binary() and not v.fixed:
            v.fix(float(round(v.value or 0.0)))
            fixed.append(v)
    try:
        lp = SolverFactory("highs")
        res = lp.solve(m_, time_limit=time_limit, load_solutions=False, raise_exception_on_nonoptimal_result=False,
                       threads=highs_threads(1))
        ok = res.termination_condition == TerminationCondition.convergenceCriteriaSatisfied
        if ok:
            res.solution_loader.load_vars()
    finally:
        for v in fixed:
            v.unfix()
    return ok


# -- refinement ----------------------------------------------------------------------------
def retime(instance: Instance, g: GridPlan) -> np.ndarray:
    r"""Step durations with exact norms for the fixed waypoints (module docstring), by an LP.

    :math:`\min \sum_n \delta_n` s.t. :math:`\delta_n \ge \ell_n = \max_m \|q_{m,n+1} - q_{mn}\| / V_{max}`
    and :math:`\sum_{n \in N_k} \delta_n \ge T_k` over the steps in which CP *k*
    is collected. ``dt`` per step is feasible, so the LP is, and its optimum
    is at most the grid's ``L dt``. Lengths get a relative margin of 1e-9 and
    hovers 1e-7 s, against the LP solver's tolerances.
    """
    from scipy.optimize import linprog

    L = g.num_steps
    ell = np.max(np.linalg.norm(np.diff(g.q, axis=0), axis=2), axis=1) / instance.v_max * (1 + 1e-9)
    rows, rhs = [], []
    for k in range(instance.num_cps):
        steps = [n for n in range(L) if k in g.collect[n]]
        if instance.cps[k].hover > 0 and steps:
            r = np.zeros(L)
            r[steps] = -1.0
            rows.append(r)
            rhs.append(-(instance.cps[k].hover + 1e-7))
    res = linprog(np.ones(L), A_ub=np.array(rows) if rows else None, b_ub=np.array(rhs) if rhs else None,
                  bounds=[(float(lv), None) for lv in ell], method="highs")
    if res.status != 0:
        return np.full(L, g.dt)
    d = np.maximum(res.x, ell)
    d[d < 1e-9] = 0.0
    return d


REFINE_RANGE_MARGIN = 1e-4  # m inside every range in the exact refinement
REFINE_SPEED_EPS = 1e-4  # m, the speed rows' smoothing (as formulations.refine)


def refine_exact(instance: Instance, g: GridPlan, *, tol: float = 1e-9, max_iter: int = 3000
                 ) -> tuple[GridPlan, np.ndarray, str] | None:
    r"""Re-optimise the free waypoints and the step durations with exact norms (CasADi + Ipopt).

    With the grid plan's discrete choices fixed (which UAV collects which CP
    in which step, hence which knots are pinned at a CP; the spanning tree of
    every step), what is left is convex:

    .. math::

        \min \sum_n \delta_n \quad\text{s.t.}\quad
        \|q_{m,n+1} - q_{mn}\| \le V_{max} \delta_n,\quad
        \sum_{n \in N_k} \delta_n \ge T_k,\quad
        \|q_{it} - q_{jt}\| \le r_e\ (e \text{ in the tree of step } n,\ t = n, n+1),\quad
        u_{abn} \cdot (q_{at} - q_{bt}) \ge d_{safe}\ (t = n, n+1)

    Ranges at both knots of a step keep the edge along the step (Prop. 1:
    all UAVs move linearly in step). The separation rows are linear: for every
    pair and step, :math:`u_{abn}` is the unit vector to the input's closest
    approach of the pair on that step; the input satisfies them (the closest
    point of a segment to the origin separates it from the disk), and since
    they are linear they keep the pair :math:`d_{safe}` apart along the whole
    step of the output. Rows are written as in :mod:`formulations.refine`
    (squared ranges, the convex perspective speed row
    :math:`(\|d\|^2 + \epsilon^2)/\delta - \delta \le 0`, scaled units), so every
    KKT point is a global optimum. The result's durations are recomputed by
    :func:`retime` from the returned positions (exact norms and hovers), so
    speed and data never rest on the solver's tolerance. ``None`` when
    CasADi is missing or Ipopt fails; then the caller keeps :func:`retime`.
    Returns the new grid plan (same steps and trees), its durations and
    Ipopt's status.
    """
    try:
        import casadi as ca
    except ModuleNotFoundError:
        return None
    M, L = instance.num_uavs, g.num_steps
    if g.trees is None or L == 0:
        return None
    S = max(instance.r_u2u, instance.r_u2b)  # length unit
    tu = S / instance.v_max  # time unit
    bs = np.asarray(instance.bs, float)
    q0 = (g.q[:L] - bs) / S  # knots 0..L-1; knot L is knot 0
    pinned = {}
    for n in range(L):
        for m in range(M):
            k = int(g.collect[n, m])
            if k >= 0:
                pinned[(m, n)] = k
                pinned[(m, (n + 1) % L)] = k
    nq = 2 * M * L
    x = ca.SX.sym("x", nq + L)

    def pos(m: int, t: int):
        i = 2 * (m * L + (t % L))
        return x[i:i + 2]

    def node(i: int, t: int):
        return ca.SX.zeros(2, 1) if i == 0 else pos(i - 1, t)

    lbx = np.full(nq + L, -np.inf)
    ubx = np.full(nq + L, np.inf)
    x0 = np.zeros(nq + L)
    for m in range(M):
        for t in range(L):
            i = 2 * (m * L + t)
            x0[i:i + 2] = q0[t, m]
            if (m, t) in pinned:
                p = (instance.cp_xy[pinned[(m, t)]] - bs) / S
                lbx[i:i + 2] = ubx[i:i + 2] = p
                x0[i:i + 2] = p
    eps = REFINE_SPEED_EPS / S
    d0 = retime(instance, g) / tu
    x0[nq:] = np.maximum(d0, 10 * eps)
    lbx[nq:] = 0.0
    rows, lo, hi = [], [], []
    for n in range(L):
        f = x[nq + n]
        for m in range(M):
            rows.append((ca.sumsqr(pos(m, n + 1) - pos(m, n)) + eps ** 2) / f - f)
            lo.append(-np.inf)
            hi.append(0.0)
    for k in range(instance.num_cps):
        steps = [n for n in range(L) if k in g.collect[n]]
        if steps and instance.cps[k].hover > 0:
            rows.append(sum(x[nq + n] for n in steps))
            lo.append((instance.cps[k].hover + 1e-7) / tu)
            hi.append(np.inf)
    for n in range(L):
        for (i, j) in g.trees[n]:
            r = (instance.range_between(i, j) - REFINE_RANGE_MARGIN) / S
            for t in (n, n + 1):
                rows.append(ca.sumsqr(node(i, t) - node(j, t)))
                lo.append(-np.inf)
                hi.append(r * r)
    dsafe = (instance.d_safe + 10 * DIST_TOL) / S
    if instance.d_safe > 0:
        for a in range(M):
            for b in range(a + 1, M):
                for n in range(L):
                    v0, v1 = (g.q[n, a] - g.q[n, b]) / S, (g.q[n + 1, a] - g.q[n + 1, b]) / S
                    dv = v1 - v0
                    den = float(dv @ dv)
                    lam = 0.0 if den < 1e-18 else min(max(-float(v0 @ dv) / den, 0.0), 1.0)
                    vs = v0 + lam * dv
                    nv = float(np.linalg.norm(vs))
                    if nv < dsafe:
                        return None  # the input itself is too close: nothing to keep
                    u = ca.DM(vs / nv)
                    for t in (n, n + 1):
                        rows.append(ca.dot(u, pos(a, t) - pos(b, t)))
                        lo.append(dsafe)
                        hi.append(np.inf)
    from formulations.refine import ipopt_options

    opts = ipopt_options(tol, max_iter)
    solver = ca.nlpsol("refine_time", "ipopt", {"x": x, "f": ca.sum1(x[nq:]), "g": ca.vertcat(*rows)},
                       {"print_time": False, "error_on_fail": False, **{f"ipopt.{k}": v for k, v in opts.items()}})
    out = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=np.array(lo), ubg=np.array(hi))
    status = str(solver.stats().get("return_status", "unknown"))
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        return None
    xs = np.array(out["x"], dtype=float).reshape(-1)
    q = np.empty_like(g.q)
    for m in range(M):
        for t in range(L):
            i = 2 * (m * L + t)
            q[t, m] = bs + S * xs[i:i + 2]
            if (m, t) in pinned:
                q[t, m] = instance.cp_xy[pinned[(m, t)]]
    q[L] = q[0]
    ng = GridPlan(q=q, collect=g.collect, trees=g.trees, dt=g.dt, source=g.source + "+exact")
    return ng, retime(instance, ng), status


# -- the solve -------------------------------------------------------------------------------
@dataclass(frozen=True)
class TimeSolveResult(SolveResult):
    """:class:`formulations.solve.SolveResult` of the time-indexed model, with its grid facts.

    ``plan`` is a timed :class:`seamless.plan.Plan` (not a stage plan).
    ``grid_completion_time`` is the MILP's best plan on the grid (``L dt``),
    ``refined_completion_time`` the better of that plan re-timed (:func:`retime`)
    and re-optimised (:func:`refine_exact`) with exact norms (both
    ``None`` if the MILP gave no plan, or its plan was not counted);
    ``milp_plan`` is that plan (re-timed where counted), whichever plan is best.
    """

    dt: float | None = None
    horizon: int | None = None
    grid_completion_time: float | None = None
    refined_completion_time: float | None = None
    horizon_source: str | None = None
    milp_plan: Plan | None = None  # the MILP's own plan, re-timed where that was counted
    grid: GridPlan | None = None  # the MILP's grid plan (a warm start for a finer grid)

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out.update(dt=self.dt, horizon=self.horizon, horizon_source=self.horizon_source,
                   grid_completion_time=self.grid_completion_time,
                   refined_completion_time=self.refined_completion_time)
        out["certificate"] = (
            "upper = best verified P1 plan (the time-indexed MILP's plans keep every range, the speed and, where "
            "modelled, d_safe with exact norms in continuous time); the grid MILP's dual bound bounds only the grid "
            "model; lower = "
            + ("T_low of eq. (28), valid for P1 in region mode" if self.options.get("assignment") == "region"
               else "none known for P1 in joint mode")
        )
        return out


def _separation_breaks(instance: Instance, g: GridPlan) -> set[tuple[int, int, int]]:
    """Triples (a, b, step) where two UAVs come closer than d_safe along a step (exact: linear motion)."""
    out = set()
    M = instance.num_uavs
    d = instance.d_safe
    for a in range(M):
        for b in range(a + 1, M):
            v = g.q[:, a, :] - g.q[:, b, :]
            for n in range(g.num_steps):
                v0, v1 = v[n], v[n + 1]
                dv = v1 - v0
                den = float(dv @ dv)
                lam = 0.0 if den < 1e-18 else min(max(-float(v0 @ dv) / den, 0.0), 1.0)
                if float(np.linalg.norm(v0 + lam * dv)) < d - DIST_TOL:
                    out.add((a, b, n))
    return out


def _count(model: pyo.ConcreteModel) -> tuple[int, int, int]:
    vars_ = list(model.component_data_objects(pyo.Var, active=True))
    nb = sum(1 for v in vars_ if v.is_binary())
    nc = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True))
    return len(vars_), nb, nc


def _seed_grids(instance: Instance, opts: TimeMilpOptions, warm_start: StagePlan | None,
                notes: list[str], warm_grid: GridPlan | None = None) -> list[GridPlan]:
    """Grid-feasible plans from stage plans (module docstring, *Horizon*), shortest first."""
    from heuristics.base import run_method

    c = opts.shrink
    found: list[GridPlan] = []
    tries: list[tuple[str, Any]] = []
    try:
        shrunk = replace(instance, r_u2u=c * instance.r_u2u - SHRINK_MARGIN, r_u2b=c * instance.r_u2b - SHRINK_MARGIN)
        tries.append(("pmtp@c*r", lambda: run_method("pmtp", shrunk).stage_plan))
    except InputError as exc:
        notes.append(f"horizon: ranges shrunk to c r leave a CP out of reach ({exc}); PMTP at c r not tried")
    tries.append(("pmtp", lambda: run_method("pmtp", instance).stage_plan))
    tries.append(("cstp", lambda: run_method("cstp", instance).stage_plan))
    if warm_start is not None:
        tries.append((warm_start.method, lambda: warm_start))
    for name, make in tries:
        try:
            sp = make()
        except (PlanningError, InputError) as exc:
            notes.append(f"horizon: {name} failed ({exc})")
            continue
        if sp is None:
            continue
        g = grid_from_stage_plan(instance, replace(sp, method=name), opts.dt, opts.polygon)
        if g is None:
            notes.append(f"horizon: {name}'s stage plan breaks the inscribed range polygons; not a grid plan")
            continue
        if g.num_steps <= MAX_STEPS and not _separation_breaks(instance, g):
            found.append(g)
        else:
            notes.append(f"horizon: {name}'s grid plan breaks d_safe or is too long; not used")
    if warm_grid is not None:
        g = subdivide(warm_grid, opts.dt)
        if g is None:
            notes.append(f"horizon: the warm grid's step {warm_grid.dt} s is not a multiple of dt; not used")
        elif _separation_breaks(instance, g):
            notes.append("horizon: the warm grid breaks d_safe; not used")
        else:
            found.append(g)
    found.sort(key=lambda g: (g.num_steps, 0 if "/" in g.source else 1))  # on ties, the coarser MILP's plan
    return found


def solve_time_milp(
    instance: Instance,
    *,
    dt: float,
    assignment: str = "region",
    time_limit: float | None = None,
    gap: float | None = None,
    threads: int | None = None,
    polygon: int = 32,
    horizon: int | None = None,
    d_safe: bool = False,
    sep_polygon: int = 8,
    sep_rounds: int = 5,
    refine: bool = True,
    symmetry: bool = True,
    cuts: bool = True,
    warm_start: StagePlan | None = None,
    warm_grid: GridPlan | None = None,
) -> TimeSolveResult:
    """Solve the time-indexed MILP of P1 and return the verified result (module docstring).

    ``time_limit`` bounds the HiGHS time of the first solve and the separation
    rounds together, except that the first separation round always runs, with
    at least a quarter of it (so at most 1.25 ``time_limit`` in all); a solve
    stopped by it returns its incumbent and dual bound (``runs``).
    ``warm_start`` is an extra stage plan tried for the horizon and the first
    incumbent; ``warm_grid`` a grid plan of a coarser grid whose step is a
    multiple of ``dt`` (:func:`subdivide`), for the same. Candidates offered for ``upper_bound``: the MILP's grid plan,
    its re-timed plan (``refine``), and the best seed grid plan and its
    re-timing (so the upper bound is never worse than the seed's PMTP plan
    where that fits the grid). Every one goes through the verifier.
    """
    from heuristics.bound import lower_bound as t_low_bound

    if time_limit is not None and not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise InputError("time_limit", time_limit, "must be positive")
    if gap is not None and not 0 <= gap < 1:
        raise InputError("gap", gap, "must be in [0, 1)")
    if threads is not None and threads < 1:
        raise InputError("threads", threads, "must be at least 1")
    if not isinstance(sep_rounds, int) or sep_rounds < 0:
        raise InputError("sep_rounds", sep_rounds, "must be a non-negative integer")
    t0 = time.perf_counter()
    notes: list[str] = []
    opts = TimeMilpOptions(dt=dt, assignment=assignment, polygon=polygon, horizon=horizon, d_safe=d_safe,
                           sep_polygon=sep_polygon, symmetry=symmetry, cuts=cuts)  # checks the input first
    t_low = None
    if assignment == "region":
        lb = t_low_bound(instance)
        t_low = lb.t_low
        opts = replace(opts, tour_bounds=tuple(u.tour_lower_bound for u in lb.per_uav))
    seeds = _seed_grids(instance, opts, warm_start, notes, warm_grid)
    if horizon is not None:
        N, hsrc = horizon, "given"
    elif seeds:
        N, hsrc = seeds[0].num_steps, seeds[0].source
    else:
        notes.append("no grid-feasible plan to set the horizon (the seed plans break the inscribed ranges); "
                     "raise the polygon's J, give a horizon or a warm start")
        return TimeSolveResult(
            status="no_plan", lower_bound=t_low, upper_bound=None, gap=None, t_low=t_low, plan=None,
            plan_source=None, runs=(), candidates=(), wall_s=time.perf_counter() - t0,
            options=dict(formulation="time-milp", assignment=assignment, dt=opts.dt, time_limit=time_limit, gap=gap,
                         threads=threads, polygon=polygon, horizon=None, d_safe=d_safe, refine=refine),
            notes=tuple(notes), dt=opts.dt,
        )
    notes.append(f"horizon N = {N} steps of {opts.dt} s ({N * opts.dt:.1f} s) from {hsrc}")
    candidates: list[Candidate] = []
    best: dict[str, Any] = {"T": math.inf, "plan": None, "source": None}

    def offer(plan: Plan, source: str) -> float | None:
        rep = verify(instance, plan)
        if rep.feasible:
            candidates.append(Candidate(source, rep.completion_time, True, "verified"))
            if rep.completion_time < best["T"] - 1e-9:
                best.update(T=rep.completion_time, plan=plan, source=source)
            return rep.completion_time
        kinds = sorted({v.kind for v in rep.violations})
        candidates.append(Candidate(source, None, False,
                                    f"infeasible ({', '.join(kinds)}; first: {rep.violations[0].detail}); not counted"))
        return None

    t1 = time.perf_counter()
    tm = build_time_milp(instance, opts, N)
    accepted: GridPlan | None = None  # the shortest seed the model accepts (after the LP completion)
    for g in seeds:
        if g.num_steps > N:
            if horizon is not None:
                continue
            N = g.num_steps  # the shorter seeds were refused: the horizon of the next one
            notes.append(f"horizon raised to N = {N} steps ({g.source})")
            tm = build_time_milp(instance, opts, N)
        if _set_start(tm, g) and _complete_start(tm):
            accepted = g
            notes.append(f"warm-started from {g.source} ({g.num_steps} steps)")
            break
        notes.append(f"{g.source} does not fit this model as a start; not used")
    build_s = time.perf_counter() - t1
    notes.extend(tm.notes)
    opt = SolverFactory("highs")
    runs: list[MilpRun] = []
    grid_T = refined_T = None
    grid: GridPlan | None = None
    spent = 0.0
    for rnd in range(sep_rounds + 1):
        nv, nb, nc = _count(tm.model)
        pushed = False
        if accepted is not None and (rnd == 0 or (_set_start(tm, accepted) and _complete_start(tm))):
            push_mip_start(opt, tm.model)  # round 0: the values are already the completed start
            pushed = True
        # the time limit bounds all rounds together, but a separation round always gets a quarter of it
        left = None if time_limit is None else max(time_limit - spent, 0.25 * time_limit if rnd else 0.01)
        ts = time.perf_counter()
        res = opt.solve(tm.model, time_limit=left, rel_gap=0.0 if gap is None else gap,
                        abs_gap=1e-9 if gap is None else None, threads=highs_threads(threads), load_solutions=False,
                        raise_exception_on_nonoptimal_result=False)
        tc = res.termination_condition
        if tc in (TerminationCondition.unknown, TerminationCondition.error) and res.incumbent_objective is None:
            # a fallback: HiGHS ends at once with no status when its global scheduler was started with another
            # thread count (seamless.highs.highs_threads now resets it); try once more with a fresh instance
            notes.append(f"HiGHS ended with {tc.name} and no incumbent; solved again with a fresh instance")
            opt = SolverFactory("highs")
            if pushed and _set_start(tm, accepted) and _complete_start(tm):
                push_mip_start(opt, tm.model)
            left = None if time_limit is None else max(time_limit - (time.perf_counter() - ts) - spent, 0.01)
            res = opt.solve(tm.model, time_limit=left, rel_gap=0.0 if gap is None else gap,
                            abs_gap=1e-9 if gap is None else None, threads=highs_threads(threads), load_solutions=False,
                            raise_exception_on_nonoptimal_result=False)
            tc = res.termination_condition
        wall = time.perf_counter() - ts
        spent += wall
        bound = math.inf if tc == TerminationCondition.provenInfeasible else res.objective_bound
        grid = None
        if res.incumbent_objective is not None:
            res.solution_loader.load_vars()
            grid = grid_from_model(tm)
        elif pushed and rnd == 0 and tc != TerminationCondition.provenInfeasible:
            # HiGHS stopped (time limit) before it took the start in; the start is a feasible point of the
            # model all the same (LP-completed), so it stands as the grid model's incumbent
            grid = replace(accepted, source="time-milp(start)")
            notes.append(f"HiGHS returned no incumbent ({tc.name}) although given a feasible start; "
                         f"the start ({accepted.source}) stands as the grid model's incumbent")
        runs.append(MilpRun(
            variant="time-indexed" if rnd == 0 else f"time-indexed+sep{rnd}", status=tc.name,
            objective=res.incumbent_objective, bound=None if bound is None else float(bound),
            nodes=int(getattr(res.extra_info, "mip_node_count", 0) or 0), wall_s=wall,
            build_s=build_s if rnd == 0 else 0.0, stage_plan=None,
            proven_optimal=tc == TerminationCondition.convergenceCriteriaSatisfied and (gap is None or gap == 0),
            num_vars=nv, num_binaries=nb, num_constraints=nc,
        ))
        if grid is None:
            break
        breaks = _separation_breaks(instance, grid)
        if not breaks or rnd == sep_rounds or (rnd >= 1 and time_limit is not None and spent >= time_limit):
            if breaks:
                notes.append(f"d_safe still broken along {len(breaks)} (pair, step) after {rnd} separation rounds")
            break
        added = separation_along_steps(tm, breaks)
        notes.append(f"separation round {rnd + 1}: d_safe rows on {added} (pair, step)")
        if added == 0:
            break
    milp_plan = None
    if grid is not None:
        assign = assignment
        p_grid = grid.to_plan(instance, method=f"time-milp(dt={opts.dt:g})", assignment=assign)
        grid_T = offer(p_grid, "time-milp")
        milp_plan = p_grid if grid_T is not None else None
        if refine:
            d = retime(instance, grid)
            p_re = grid.to_plan(instance, d, method=f"time-milp(dt={opts.dt:g})+retime", assignment=assign)
            retimed_T = offer(p_re, "time-milp+retime")
            if retimed_T is not None:
                milp_plan, refined_T = p_re, retimed_T
            ex = refine_exact(instance, grid)
            if ex is None:
                notes.append("exact refinement of the MILP's plan failed or was not possible; re-timing kept")
            else:
                p_ex = ex[0].to_plan(instance, ex[1], method=f"time-milp(dt={opts.dt:g})+exact", assignment=assign)
                ex_T = offer(p_ex, "time-milp+exact")
                if ex_T is not None and (refined_T is None or ex_T < refined_T):
                    milp_plan, refined_T = p_ex, ex_T
    if seeds:
        s0 = seeds[0]
        offer(s0.to_plan(instance, method=s0.source, assignment=assignment), s0.source)
        if refine:
            offer(s0.to_plan(instance, retime(instance, s0), method=f"{s0.source}+retime", assignment=assignment),
                  f"{s0.source}+retime")
    upper = best["T"] if best["plan"] is not None else None
    lower = t_low
    gap_v = None
    if lower is not None and upper is not None and upper > 0:
        gap_v = max(0.0, (upper - lower) / upper)
    if upper is not None and gap_v is not None and gap_v <= OPTIMAL_GAP:
        status = "optimal"
    elif upper is not None:
        status = "feasible"
    elif runs and runs[-1].status == "provenInfeasible":
        status = "infeasible"
    else:
        status = "no_plan"
    if runs and runs[0].proven_optimal:
        notes.append("the grid MILP was proven optimal: an optimum of the grid model (an upper bound on P1)")
    options = dict(formulation="time-milp", assignment=assignment, dt=opts.dt, time_limit=time_limit, gap=gap,
                   threads=threads, polygon=polygon, horizon=N, d_safe=d_safe, sep_polygon=sep_polygon,
                   sep_rounds=sep_rounds, refine=refine, symmetry=symmetry, cuts=cuts,
                   warm_start=warm_start.method if warm_start is not None else None)
    return TimeSolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best["plan"],
        plan_source=best["source"], runs=tuple(runs), candidates=tuple(candidates), wall_s=time.perf_counter() - t0,
        options=options, notes=tuple(notes), dt=opts.dt, horizon=N, grid_completion_time=grid_T,
        refined_completion_time=refined_T, horizon_source=hsrc, milp_plan=milp_plan,
        grid=grid if grid_T is not None else None,
    )
