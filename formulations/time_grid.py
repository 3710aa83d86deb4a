r"""Grid plans of the time-indexed MILP of P1: made from stage plans, subdivided, re-timed.

A :class:`GridPlan` is what the time-indexed model (:mod:`formulations.time_milp`)
plans: every UAV's position at every knot of a uniform grid of ``dt``
seconds, the collection steps and a backhaul tree per step.
:func:`grid_from_stage_plan` makes one from a stage plan (the model's horizon
and first incumbent), :func:`subdivide` halves a coarse grid's steps, and

**Refinement** (:func:`retime`): with the waypoints fixed, the steps are
re-timed by a small LP with exact norms,
:math:`\min \sum_n \delta_n` s.t. :math:`\delta_n \ge \max_m \|q_{m,n+1} - q_{mn}\| / V_{max}`
and :math:`\sum_{n \in N_k} \delta_n \ge T_k`. Every UAV still covers the same
segment during step *n* (only its speed changes, and all UAVs still start and
end the step together), so the relative paths, hence ranges (Prop. 1) and
:math:`d_{safe}`, are unchanged; speed and data hold by the LP's rows. It
removes the grid's rounding of hovers and flights, not that of the waypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formulations.stage_milp import directions
from seamless.instance import Instance
from seamless.plan import Plan, StagePlan, Trajectory, step_collections
from seamless.verify import DIST_TOL

__all__ = ["GridPlan", "hover_steps", "grid_from_stage_plan", "subdivide", "retime", "separation_breaks",
           "SPEED_MARGIN", "ROW_MARGIN"]

ROW_MARGIN = 0.05  # m inside every range row (formulations.time_milp, *Margins*)
SPEED_MARGIN = 1e-4  # relative, inside every speed row: c V_max dt (1 - 1e-4); halves exactly when dt does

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
        """The timed plan (docs/model.md section 5); ``durations`` default ``dt`` per step."""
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
        return Plan(uavs=uavs, collect=step_collections(self.collect, t), completion_time=T,
                    method=method or self.source,
                    assignment=assignment, extra={"dt": self.dt, "steps": L})


def hover_steps(instance: Instance, dt: float) -> np.ndarray:
    """``n_k = ceil(T_k / dt - 1e-9)``: whole steps that cover every CP's hover (module docstring)."""
    return np.array([max(0, math.ceil(h / dt - 1e-9)) for h in instance.hover], dtype=int)


def _polygon_ok(v: np.ndarray, radius: float, J: int, tol: float = 1e-7) -> bool:
    """``u_l . v <= cos(pi/J) radius - ROW_MARGIN`` for every direction (the model's range rows)."""
    return bool(np.max(directions(J) @ v) <= math.cos(math.pi / J) * radius - ROW_MARGIN + tol)


def grid_from_stage_plan(instance: Instance, plan: StagePlan, dt: float, polygon: int = 32,
                         tol: float = 1e-7, max_steps: int | None = None) -> GridPlan | None:
    """A grid-feasible plan made from a stage plan, or ``None`` where it does not fit.

    Every stage becomes ``max n_k`` hover steps over its served CPs (each served
    UAV collects its CP in the first ``n_k`` of them); every transition becomes
    ``ceil(f_s / (c dt (1 - SPEED_MARGIN)) - 1e-9)`` equal steps along the
    straight flights (each inside the model's speed rows).
    The transition's tree is used for its steps and for the stage's hover. The
    plan fits when every tree edge satisfies the inscribed range polygon at
    both stages (to ``tol`` m); by linearity it then does at every knot in between.
    A plan longer than ``max_steps`` steps is ``None`` too, found before any
    step is made.
    """
    M, J = instance.num_uavs, polygon
    c = math.cos(math.pi / J)
    nk = hover_steps(instance, dt)
    stages = plan.stages
    S = len(stages)
    if max_steps is not None:
        fly = plan.flights(instance) * instance.v_max / (c * instance.v_max * dt * (1 - SPEED_MARGIN))
        hov = [max((int(nk[k]) for _, k in st.serve), default=0) for st in stages]
        if sum(hov) + float(np.sum(np.ceil(fly))) > max_steps:
            return None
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


def separation_breaks(instance: Instance, g: GridPlan) -> set[tuple[int, int, int]]:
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
