r"""A time-indexed MILP of problem P1 (docs/model.md sections 5, 8; the paper's eqs. 7-16).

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
one valid lower bound on P1 known here is ``T_low`` of eq. (28) (docs/model.md
section 7; it ignores the backhaul, so it holds for P1 in region mode): it is
reported as ``lower_bound`` in region mode, and ``lower_bound`` is ``None`` in
joint mode. :math:`d_{safe}` is modelled as a restriction as well (see
:func:`separation_along_steps`), so a plan the model admits keeps it along the
steps where the rows are present.

**Margins.** The range rows are written ``ROW_MARGIN`` = 5 cm inside the
polygons (:math:`c\,r_e - 0.05`), the speed rows a relative 1e-4 inside
(:math:`c V_{max}\Delta (1 - 10^{-4})`, 1.5 cm at 30 m/s and 5 s; relative, so that a
step cut in halves keeps it exactly), and the separation rows 10 cm outside
:math:`d_{safe}`. A collection binary may be
fractional by HiGHS's integrality tolerance (1e-6), which the big-M rows turn
into up to about a centimetre of position error; the read-back snaps every
collector onto its CP, and the margins keep the snapped plan inside the exact
rows (so it passes the verifier and can seed a finer grid).

The solve (horizon, warm starts, separation rounds, refinement) is in
:mod:`formulations.time_solve`; grid plans and re-timing in :mod:`formulations.time_grid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.factory import SolverFactory
from pyomo.contrib.solver.common.results import TerminationCondition

from formulations.milp_solve import tree_from
from formulations.options import AssignmentOption, PolygonOption, SolveOptions, SolverOption
from formulations.stage_milp import along, directions, position_box, range_big_m
from formulations.time_grid import ROW_MARGIN, SPEED_MARGIN, GridPlan, hover_steps
from seamless.errors import InputError
from seamless.highs import highs_threads
from seamless.instance import Instance
from seamless.method import option
from seamless.plan import tree_paths

__all__ = ["TimeMilpOptions", "TimeModel", "build_time_milp", "grid_from_model", "separation_along_steps",
           "set_start", "complete_start", "MAX_STEPS", "SEP_MARGIN"]

MAX_STEPS = 20000  # a horizon longer than this is refused (dt far too small for the instance)
SEP_MARGIN = 0.1  # m beyond d_safe in the separation rows

# -- options and data -----------------------------------------------------------------
@dataclass(frozen=True)
class TimeMilpOptions(SolveOptions, AssignmentOption, PolygonOption, SolverOption):
    """The time-indexed MILP and its solve (``formulations.time_solve.solve_time_milp``).

    ``polygon`` is the ``J`` of the inscribed polygons of the speed and range
    rows; ``tour_bounds`` (proven lower bounds on every UAV's closed tour, in
    region mode) is filled in by the solve.
    """

    dt: float | None = option(None, "the grid step (s); required", above=0)
    horizon: int | None = option(None, "the number of steps N (none: from a grid-feasible plan)", low=1)
    d_safe: bool = option(False, "model d_safe along every step for every pair from the start (otherwise only "
                                 "where the verifier found it broken)")
    sep_polygon: int = option(8, "directions of the separation disjunction", low=3)
    sep_rounds: int = option(5, "re-solves with d_safe rows where the plan broke it", low=0)
    symmetry: bool = option(True, "add the symmetry breaking of break_symmetry")
    cuts: bool = option(True, "add the valid inequalities of add_valid_cuts")
    refine: bool = option(True, "re-time and re-optimise the MILP's plan with exact norms")
    warm_start: str | None = option(None, "stage plan file tried for the horizon and the first incumbent",
                                    bench=False, metavar="FILE")
    tour_bounds: tuple[float, ...] | None = option(None, "proven lower bounds on every UAV's closed tour",
                                                   cli=False, bench=False)

    def check(self) -> None:
        if self.dt is None:
            raise InputError("dt", None, "the time-milp formulation needs a step length in seconds")

    @property
    def shrink(self) -> float:
        """``c = cos(pi / J)``: the inscribed polygon's apothem over its circumradius."""
        return math.cos(math.pi / self.polygon)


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
    r"""Every CP is collected for :math:`n_k` steps by one UAV (eqs. 7, 9; docs/model.md section 5, item 2).

    Region: :math:`\sum_n x_{o(k) k n} \ge n_k` for the owner :math:`o(k)`.
    Joint: :math:`\sum_m w_{mk} = 1`, :math:`x_{mkn} \le w_{mk}`,
    :math:`\sum_n x_{mkn} \ge n_k w_{mk}`, so the steps of one CP are all by
    one UAV. Steps need not be consecutive (a CP may be collected in several
    intervals, docs/model.md section 5). A CP with :math:`T_k = 0` needs none.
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
    knots), as docs/model.md section 5, item 2 requires. Written per UAV, knot end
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
    direction (docs/model.md section 8), times ``1 - SPEED_MARGIN``: it implies the exact norm bound.
    """
    m_, inst = tm.model, tm.instance
    U = directions(tm.options.polygon)
    cap = tm.options.shrink * inst.v_max * tm.options.dt * (1 - SPEED_MARGIN)
    m_.L = pyo.RangeSet(0, len(U) - 1)
    m_.speed = pyo.Constraint(
        m_.U, m_.N, m_.L,
        rule=lambda _, m, n, l: float(U[l, 0]) * (m_.q[m, n + 1, 0] - m_.q[m, n, 0])
        + float(U[l, 1]) * (m_.q[m, n + 1, 1] - m_.q[m, n, 1]) <= cap,
    )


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
    m_, inst = tm.model, tm.instance
    U = directions(tm.options.polygon)
    c = tm.options.shrink
    bs = np.asarray(inst.bs, float)
    rows = []
    for (i, j) in tm.edges:
        r = inst.range_between(i, j)
        for l in range(len(U)):
            rr = c * r - ROW_MARGIN
            bm = range_big_m(U[l], i, tm.box, bs) - rr
            if bm > 0:
                rows.append((i, j, l, rr, bm))
    m_.R = pyo.RangeSet(0, len(rows) - 1) if rows else pyo.Set(initialize=[])

    def rule(_, nr, t):
        i, j, l, rr, bm = rows[nr]
        u = U[l]
        lhs = along(m_, inst, u, i, j, t)
        return lhs <= rr + bm * (1 - m_.b[(i, j), t])

    m_.in_range = pyo.Constraint(m_.R, m_.T, rule=rule)
    m_.on_start = pyo.Constraint(m_.E, m_.N, rule=lambda _, i, j, n: m_.a[(i, j), n] <= m_.b[(i, j), n])
    m_.on_end = pyo.Constraint(m_.E, m_.N, rule=lambda _, i, j, n: m_.a[(i, j), n] <= m_.b[(i, j), n + 1])


def backhaul_tree_as_flow(tm: TimeModel) -> None:
    """Every step's usable edges connect every UAV to the BS (eqs. 12-13), single-commodity flow.

    The BS sends ``M`` units, every UAV keeps one, an arc carries at most ``M``
    where its edge is usable. Some spanning tree of usable edges then exists,
    which is all connectivity needs (docs/model.md section 8).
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
    U = directions(tm.options.sep_polygon)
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
      is allowed, docs/model.md section 5), so the CP ``k*`` with the longest hover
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
        tr = tree_from([e for e in tm.edges if pyo.value(m_.a[e, n]) > 0.5], M)
        if tr is None:
            return None
        trees.append(tr)
    return GridPlan(q=q, collect=coll, trees=tuple(trees), dt=tm.options.dt, source="time-milp")


def set_start(tm: TimeModel, g: GridPlan) -> bool:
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
    U = directions(tm.options.sep_polygon)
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


def complete_start(tm: TimeModel, time_limit: float = 30.0) -> bool:
    """Make the values set by :func:`set_start` an exactly feasible point, or say it cannot.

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
