r"""Step plans, the asynchronous form of a P1 plan, and their exact re-optimisation.

A *step plan* cuts the mission at ``L`` knots shared by all UAVs. During step
``n`` (from knot ``n`` to knot ``n + 1``; knot ``L`` is knot ``0``, so the plan
is closed, eq. 16) every UAV flies a straight line at constant speed. In each
step a UAV either *collects* one CP ``k`` (it is held at ``p_k`` at both knots
of the step) or is *free*. A CP's collection may span several consecutive
steps, and the other UAVs move during them: this is what P1 allows and the
stage model of P2 does not (there every UAV waits for the longest hover of its
stage). Each step carries one spanning tree of the BS (node 0) and the UAVs
(node ``m + 1``).

With the discrete choices fixed (who collects which CP in which step, and the
trees), the knot positions ``q_{m,t}`` and the step durations ``delta_n`` solve
a convex program:

.. math::

    \min \sum_n \delta_n \quad \text{s.t.}\quad
    \|q_{m,n+1} - q_{m,n}\| \le V_{max}\,\delta_n                     \qquad \text{(eq. 15)}

    \textstyle\sum_{n \in N_k} \delta_n \ge T_k                        \qquad \text{(eqs. 7-9)}

    \|q_{i,t} - q_{j,t}\| \le r_{ij}, \ t \in \{n, n+1\},\ (i, j) \in \text{tree}_n
                                                                         \qquad \text{(eqs. 11-13)}

    u_{abn} \cdot (q_{a,t} - q_{b,t}) \ge d_{safe}, \ t \in \{n, n+1\}  \qquad \text{(eq. 14)}

``N_k`` is the set of steps in which CP ``k`` is collected; collecting UAVs are
fixed at their CPs (not variables). Why the rows suffice, in continuous time:
within a step every UAV moves linearly, so the relative position of any two
nodes moves along a segment; a norm bound that holds at both ends of a segment
holds along it (convexity, the paper's Proposition 1), and so does a linear
bound. The separation rows are a linear *restriction*: ``u_{abn}`` is the unit
vector of the pair's relative position at its closest approach in the input
on step ``n``; the input keeps the row wherever it kept ``d_safe`` there (the
closest point of a segment to the origin separates it from the disk), so the
input stays feasible. Rows are written only for pairs that come within
``d_safe + SEP_WATCH`` on a step in the input; any other pair that the
optimiser brings too close is caught by the verifier and gets its row in the
next round (:func:`polish`).

Every row is convex and the objective linear, so every KKT point is a global
optimum of the program (the argument of :mod:`formulations.refine`). As there,
the speed rows are written in the convex perspective form
``(||d||^2 + eps^2) / delta - delta <= 0`` (smooth on ``delta > 0``, at most
``eps`` m stricter than the cone), ranges as squared norms shrunk by
``RANGE_MARGIN``, and everything in scaled units (lengths in ``max(r_u2u,
r_u2b)``, times in that over ``V_max``). The solver's durations are never
used: :func:`retime` recomputes them from the returned positions by a small LP
with exact norms, so speed and data hold exactly; the ranges hold with the
margin.

A stage plan (docs/model.md section 6) is a step plan (:func:`from_stage_plan`):
each stage becomes one step per distinct hover level of its served CPs (the
CP with the shortest hover is released first) and one flight step, all with
the stage's transition tree. Its positions are feasible for the program (the
tree is in range at both stages, hence at every knot of the straight
transition), so the re-optimised plan is never slower than the stage plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from seamless.instance import Instance
from seamless.plan import Plan, StagePlan, Trajectory, step_collections

__all__ = [
    "StepPlan",
    "from_stage_plan",
    "retime",
    "to_plan",
    "bottleneck_trees",
    "tree_slack",
    "reoptimise",
    "separation_rows",
    "join_steps",
]

SPEED_EPS = 1e-4  # m, smoothing of the speed rows
RANGE_MARGIN = 1e-3  # m inside every range in the program (the verifier allows 1e-3 beyond)
SEP_MARGIN = 0.05  # m beyond d_safe in the separation rows
SEP_WATCH = 300.0  # m: pairs within d_safe + this on a step in the input get a separation row
TOL = 1e-9  # Ipopt's tolerance in scaled units
STEP_MIN = 0.05  # s: least duration of a step in the program (retime may shorten it again)


@dataclass(frozen=True)
class StepPlan:
    """A step plan (module docstring).

    Attributes
    ----------
    q
        Knot positions ``(L, M, 2)``; knot ``L`` is knot ``0``.
    collect
        ``(L, M)`` integers: the CP that UAV ``m`` collects during step ``n``, or -1.
    trees
        One spanning tree per step: edges ``(i, j)``, node 0 the BS, node ``m + 1`` UAV ``m``.
    stage
        ``(L,)`` integers: the stage of the structure each step belongs to, or
        ``None`` (bookkeeping for the search; no part of the plan).
    """

    q: np.ndarray
    collect: np.ndarray
    trees: tuple[tuple[tuple[int, int], ...], ...]
    stage: np.ndarray | None = None

    @property
    def num_steps(self) -> int:
        return int(self.collect.shape[0])

    def knot(self, t: int) -> np.ndarray:
        return self.q[t % self.num_steps]


def _pinned(instance: Instance, collect: np.ndarray) -> dict[tuple[int, int], int]:
    """``(knot, uav) -> CP`` for every knot at which a UAV is held at a CP."""
    L, M = collect.shape
    out: dict[tuple[int, int], int] = {}
    for n in range(L):
        for m in range(M):
            k = int(collect[n, m])
            if k >= 0:
                out[(n, m)] = k
                out[((n + 1) % L, m)] = k
    return out


def from_stage_plan(instance: Instance, plan: StagePlan) -> StepPlan:
    """The step plan of a stage plan (module docstring); same completion time after :func:`retime`."""
    M = instance.num_uavs
    hov = instance.hover
    knots, rows, trees = [], [], []
    for st in plan.stages:
        tree = tuple(tuple(sorted(e)) for e in st.tree)
        served = [(m, k) for m, k in st.serve if hov[k] > 0]
        for h in sorted({float(hov[k]) for _, k in served}):
            row = np.full(M, -1, dtype=int)
            for m, k in served:
                if hov[k] >= h:
                    row[m] = k
            knots.append(np.array(st.xy, float))
            rows.append(row)
            trees.append(tree)
        knots.append(np.array(st.xy, float))  # the flight to the next stage
        rows.append(np.full(M, -1, dtype=int))
        trees.append(tree)
    return StepPlan(np.stack(knots), np.stack(rows), tuple(trees))


def retime(instance: Instance, sp: StepPlan) -> np.ndarray:
    r"""Exact step durations for fixed knots: :math:`\min \sum \delta_n` s.t. speed and data (an LP).

    ``delta_n >= max_m ||q_{m,n+1} - q_{mn}|| / V_max`` (a relative 1e-9 longer)
    and the hover sums ``>= T_k + 1e-7``, against the LP's tolerances.
    """
    from scipy.optimize import linprog

    L = sp.num_steps
    q = sp.q
    nxt = np.roll(q, -1, axis=0)
    ell = np.max(np.linalg.norm(nxt - q, axis=2), axis=1) / instance.v_max * (1 + 1e-9)
    fast = _laminar_retime(instance, sp, ell)
    if fast is not None:
        return fast
    A, b = [], []
    for k in range(instance.num_cps):
        if instance.cps[k].hover <= 0:
            continue
        steps = np.flatnonzero((sp.collect == k).any(axis=1))
        if len(steps) == 0:
            continue
        if float(ell[steps].sum()) >= instance.cps[k].hover + 1e-7:
            continue
        r = np.zeros(L)
        r[steps] = -1.0
        A.append(r)
        b.append(-(instance.cps[k].hover + 1e-7))
    if not A:
        d = ell.copy()
    else:
        res = linprog(np.ones(L), A_ub=np.array(A), b_ub=np.array(b),
                      bounds=[(float(x), None) for x in ell], method="highs")
        if res.status != 0:  # cannot happen (ell plus hover on each row is feasible); keep it safe
            d = ell.copy()
            for r, rhs in zip(A, b):
                steps = np.flatnonzero(r)
                short = -rhs - d[steps].sum()
                if short > 0:
                    d[steps[0]] += short
        else:
            d = np.maximum(res.x, ell)
    d[d < 1e-12] = 0.0
    return d


def _laminar_retime(instance: Instance, sp: StepPlan, ell: np.ndarray) -> np.ndarray | None:
    """:func:`retime` without an LP when the CPs' step sets are laminar (any two nested or disjoint).

    Then the LP's optimum is greedy: visit the sets from the smallest up and
    add each one's shortfall to one of its steps. An added second counts for
    every set containing that step, and every smaller set inside it is
    already covered, so no cheaper completion exists. ``None`` if not laminar.
    """
    sets = []
    for k in range(instance.num_cps):
        h = instance.cps[k].hover
        if h <= 0:
            continue
        steps = np.flatnonzero((sp.collect == k).any(axis=1))
        if len(steps):
            sets.append((len(steps), frozenset(int(n) for n in steps), h + 1e-7))
    sets.sort(key=lambda x: x[0])
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            a, b = sets[i][1], sets[j][1]
            if a & b and not a <= b:
                return None
    d = ell.copy()
    for _, steps, need in sets:
        idx = sorted(steps)
        short = need - float(d[idx].sum())
        if short > 0:
            d[idx[-1]] += short
    d[d < 1e-12] = 0.0
    return d


def to_plan(instance: Instance, sp: StepPlan, durations: np.ndarray, method: str = "p1",
            assignment: str = "joint") -> Plan:
    """The timed plan (docs/model.md section 5) of a step plan with the given durations."""
    L, M = sp.collect.shape
    d = np.asarray(durations, float)
    t = np.concatenate([[0.0], np.cumsum(d)])
    keep = [0] + [n + 1 for n in range(L) if d[n] > 0]
    if len(keep) == 1:
        keep.append(L)
    keep[-1] = L
    q = np.concatenate([sp.q, sp.q[:1]], axis=0)
    uavs = tuple(Trajectory(t[keep], q[keep, m, :]) for m in range(M))
    return Plan(uavs=uavs, collect=step_collections(sp.collect, t), completion_time=float(t[-1]), method=method,
                assignment=assignment, extra={"steps": L})


# -- trees --------------------------------------------------------------------------
def _weights(instance: Instance, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``max(d_ij(a), d_ij(b)) / r_ij`` for every node pair; ``a``, ``b`` are ``(M, 2)`` positions."""
    bs = np.asarray(instance.bs, float)
    na = np.vstack([bs, a])
    nb = np.vstack([bs, b])
    da = np.linalg.norm(na[:, None] - na[None], axis=2)
    db = np.linalg.norm(nb[:, None] - nb[None], axis=2)
    r = np.full(da.shape, instance.r_u2u)
    r[0, :] = r[:, 0] = instance.r_u2b
    return np.maximum(da, db) / r


def _mst(w: np.ndarray) -> tuple[tuple[int, int], ...]:
    """Prim's minimum spanning tree from node 0 (ties to the lower index): also a minimum-bottleneck tree."""
    n = len(w)
    inside = np.zeros(n, bool)
    inside[0] = True
    best = w[0].copy()
    parent = np.zeros(n, dtype=int)
    edges = []
    for _ in range(n - 1):
        cand = np.where(inside, np.inf, best)
        v = int(np.argmin(cand))
        edges.append(tuple(sorted((int(parent[v]), v))))
        inside[v] = True
        closer = w[v] < best
        parent[closer] = v
        best = np.minimum(best, w[v])
    return tuple(sorted(edges))


def bottleneck_trees(instance: Instance, sp: StepPlan) -> tuple[tuple[tuple[int, int], ...], ...]:
    """Per step, the spanning tree of least bottleneck ``max(d(n), d(n+1)) / r`` (an MST of those weights)."""
    L = sp.num_steps
    return tuple(_mst(_weights(instance, sp.q[n], sp.q[(n + 1) % L])) for n in range(L))


def tree_slack(instance: Instance, sp: StepPlan) -> float:
    """Smallest ``r - d`` (m) over every tree edge at both knots of its step (negative: out of range)."""
    bs = np.asarray(instance.bs, float)
    L = sp.num_steps
    worst = math.inf
    for n, tree in enumerate(sp.trees):
        for t in (n, (n + 1) % L):
            nodes = np.vstack([bs, sp.q[t]])
            for i, j in tree:
                worst = min(worst, instance.range_between(i, j) - float(np.linalg.norm(nodes[i] - nodes[j])))
    return worst


# -- separation rows ------------------------------------------------------------------
def _closest(v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
    """The point of the segment ``v0 -> v1`` nearest the origin."""
    dv = v1 - v0
    den = float(dv @ dv)
    lam = 0.0 if den < 1e-18 else min(max(-float(v0 @ dv) / den, 0.0), 1.0)
    return v0 + lam * dv


def separation_rows(instance: Instance, sp: StepPlan, watch: float = SEP_WATCH,
                    extra: set[tuple[int, int, int]] = frozenset()) -> list[tuple[int, int, int, np.ndarray]]:
    """``(a, b, n, u)``: a separation row for UAVs ``a < b`` on step ``n`` (module docstring).

    Every pair that comes within ``d_safe + watch`` on a step of ``sp``, and the
    ``(a, b, n)`` of ``extra``. ``u`` is the unit vector of ``q_a - q_b`` at
    the closest approach (perpendicular to the relative motion if they meet).
    """
    if instance.d_safe <= 0:
        return []
    L, M = sp.collect.shape
    out = []
    for n in range(L):
        q0, q1 = sp.q[n], sp.q[(n + 1) % L]
        for a in range(M):
            for b in range(a + 1, M):
                v0, v1 = q0[a] - q0[b], q1[a] - q1[b]
                c = _closest(v0, v1)
                nc = float(np.hypot(*c))
                if nc > instance.d_safe + watch and (a, b, n) not in extra:
                    continue
                if nc > 1e-9:
                    u = c / nc
                else:
                    rel = v1 - v0
                    u = np.array([-rel[1], rel[0]]) / max(float(np.hypot(*rel)), 1e-12)
                out.append((a, b, n, u))
    return out


# -- the convex program ---------------------------------------------------------------
@dataclass
class Rows:
    """The program in index form: node column ``c`` is variable ``col_var[c]`` (its x; y is next) or,
    where ``col_var[c] < 0``, the constant ``col_val[c]``; ``nv`` position variables precede the
    ``L`` durations. Speed rows on columns ``sp_a - sp_b`` in step ``sp_n``; hover rows on the steps
    of ``hv_steps`` (at least ``hv_lo``); range rows ``|P_a - P_b|^2 <= rg_hi``; separation rows
    ``se_u . (P_a - P_b) >= se_lo``."""

    nv: int
    L: int
    col_var: np.ndarray
    col_val: np.ndarray
    sp_a: np.ndarray
    sp_b: np.ndarray
    sp_n: np.ndarray
    eps: float
    hv_steps: list
    hv_lo: np.ndarray
    rg_a: np.ndarray
    rg_b: np.ndarray
    rg_hi: np.ndarray
    se_a: np.ndarray
    se_b: np.ndarray
    se_u: np.ndarray
    se_lo: float


@dataclass(frozen=True)
class Reoptimised:
    """Outcome of :func:`reoptimise`: the new step plan and its exact durations, or a failure."""

    steps: StepPlan | None
    durations: np.ndarray | None
    status: str
    iterations: int


def _rows(instance: Instance, sp: StepPlan, sep, fixed: np.ndarray | None = None,
          fixed_durations: np.ndarray | None = None) -> tuple[Rows, dict, dict, np.ndarray]:
    """The program of the module docstring in index form (:class:`Rows`).

    Node ``i`` at knot ``t`` is column ``i * L + t`` (node 0 the BS, a constant
    column, as is every collecting UAV's knot).
    """
    L, M = sp.collect.shape
    S = max(instance.r_u2u, instance.r_u2b)
    bs = np.asarray(instance.bs, float)
    pinned = _pinned(instance, sp.collect)
    held = np.zeros((L, M), bool) if fixed is None else fixed
    free = [(t, m) for t in range(L) for m in range(M) if (t, m) not in pinned and not held[t, m]]
    index = {key: i for i, key in enumerate(free)}
    nv = 2 * len(free)
    col_var = np.full((M + 1) * L, -1, dtype=int)
    col_val = np.zeros(((M + 1) * L, 2))
    for m in range(M):
        for t in range(L):
            c = (m + 1) * L + t
            if (t, m) in pinned:
                col_val[c] = (instance.cp_xy[pinned[(t, m)]] - bs) / S
            elif held[t, m]:
                col_val[c] = (sp.q[t, m] - bs) / S
            else:
                col_var[c] = 2 * index[(t, m)]

    def col(i: int, t: int) -> int:
        return i * L + (t % L)

    fixed_steps = np.zeros(L, bool) if fixed_durations is None else ~np.isnan(fixed_durations)
    sa, sb, sn = [], [], []
    for n in range(L):
        for m in range(M):
            p0, p1 = pinned.get((n, m)), pinned.get(((n + 1) % L, m))
            if p0 is not None and p0 == p1:
                continue  # held at one CP for the whole step
            if fixed is not None and held[n, m] and held[(n + 1) % L, m] and fixed_steps[n]:
                continue  # kept as it was
            sa.append(col(m + 1, n + 1))
            sb.append(col(m + 1, n))
            sn.append(n)
    hv_steps, hv_lo = [], []
    for k in range(instance.num_cps):
        h = instance.cps[k].hover
        steps = np.flatnonzero((sp.collect == k).any(axis=1))
        if h > 0 and len(steps) and not fixed_steps[steps].all():
            hv_steps.append(steps.astype(int))
            hv_lo.append((h + 1e-7) * instance.v_max / S)
    ra, rb, rh = [], [], []
    for n, tree in enumerate(sp.trees):
        for t in (n, n + 1):
            for i, j in tree:
                ci, cj = col(i, t), col(j, t)
                if col_var[ci] < 0 and col_var[cj] < 0:
                    continue  # both fixed: nothing to decide
                ra.append(ci)
                rb.append(cj)
                r = (instance.range_between(i, j) - RANGE_MARGIN) / S
                rh.append(r * r)
    ea, eb, eu = [], [], []
    for a, b, n, u in sep:
        for t in (n, n + 1):
            ca_, cb_ = col(a + 1, t), col(b + 1, t)
            if col_var[ca_] < 0 and col_var[cb_] < 0:
                continue
            ea.append(ca_)
            eb.append(cb_)
            eu.append(u)
    arr = lambda v: np.array(v, dtype=int)  # noqa: E731
    R = Rows(nv=nv, L=L, col_var=col_var, col_val=col_val, sp_a=arr(sa), sp_b=arr(sb), sp_n=arr(sn),
             eps=SPEED_EPS / S, hv_steps=hv_steps, hv_lo=np.array(hv_lo), rg_a=arr(ra), rg_b=arr(rb),
             rg_hi=np.array(rh), se_a=arr(ea), se_b=arr(eb), se_u=np.array(eu).reshape(-1, 2),
             se_lo=(instance.d_safe + SEP_MARGIN) / S)
    return R, index, pinned, bs


IPOPT = {
    "tol": TOL, "constr_viol_tol": TOL, "dual_inf_tol": TOL, "compl_inf_tol": TOL,
    "acceptable_tol": 1e-7, "mu_strategy": "monotone", "nlp_scaling_method": "gradient-based",
    "bound_relax_factor": 0.0,  # keep delta > 0 strictly: the speed rows' domain
    "honor_original_bounds": "yes", "hessian_approximation": "exact", "linear_solver": "mumps",
    "print_level": 0, "sb": "yes",
}


def _solve_casadi(R: Rows, x0: np.ndarray, lbx: np.ndarray, options: dict,
                  ubx: np.ndarray | None = None) -> tuple[np.ndarray, str, int]:
    import casadi as ca

    x = ca.SX.sym("x", R.nv + R.L)
    nfree, ncols = R.nv // 2, len(R.col_var)
    free = np.flatnonzero(R.col_var >= 0)
    sel = ca.DM(ca.Sparsity.triplet(nfree, ncols, (R.col_var[free] // 2).tolist(), free.tolist()),
                np.ones(len(free)))
    P = ca.DM(R.col_val.T) + ca.mtimes(ca.reshape(x[:R.nv], 2, nfree), sel)
    delta = x[R.nv:]
    rows, lo, hi = [], [], []
    if len(R.sp_a):
        D = P[:, R.sp_a.tolist()] - P[:, R.sp_b.tolist()]
        pick = ca.DM(ca.Sparsity.triplet(len(R.sp_n), R.L, list(range(len(R.sp_n))), R.sp_n.tolist()),
                     np.ones(len(R.sp_n)))
        dn = ca.mtimes(pick, delta)  # delta of each row's step (a column, whatever the sizes)
        rows.append((ca.sum1(D * D).T + R.eps ** 2) / dn - dn)
        lo.append(np.full(len(R.sp_a), -np.inf))
        hi.append(np.zeros(len(R.sp_a)))
    for steps, h in zip(R.hv_steps, R.hv_lo):
        rows.append(ca.sum1(delta[[int(s) for s in steps]]))
        lo.append(np.array([h]))
        hi.append(np.array([np.inf]))
    if len(R.rg_a):
        D = P[:, R.rg_a.tolist()] - P[:, R.rg_b.tolist()]
        rows.append(ca.sum1(D * D).T)
        lo.append(np.full(len(R.rg_a), -np.inf))
        hi.append(R.rg_hi)
    if len(R.se_a):
        D = P[:, R.se_a.tolist()] - P[:, R.se_b.tolist()]
        rows.append(ca.sum1(D * ca.DM(R.se_u.T)).T)
        lo.append(np.full(len(R.se_a), R.se_lo))
        hi.append(np.full(len(R.se_a), np.inf))
    g = ca.vertcat(*rows) if rows else ca.SX.zeros(0, 1)
    solver = ca.nlpsol("p1_steps", "ipopt", {"x": x, "f": ca.sum1(delta), "g": g},
                       {"print_time": False, "error_on_fail": False, **{f"ipopt.{k}": v for k, v in options.items()}})
    out = solver(x0=x0, lbx=lbx, ubx=np.full(len(x0), np.inf) if ubx is None else ubx,
                 lbg=np.concatenate(lo) if lo else [], ubg=np.concatenate(hi) if hi else [])
    st = solver.stats()
    return np.array(out["x"], dtype=float).reshape(-1), str(st.get("return_status", "unknown")), \
        int(st.get("iter_count", -1))


def join_steps(collect: np.ndarray) -> np.ndarray:
    """``(L,)``: the steps in which some UAV collects and after which every one of them goes on
    collecting the same CP while another starts (a collector *joining*, :func:`heuristics.p1_place.stage_rows`)."""
    L = collect.shape[0]
    out = np.zeros(L, bool)
    for n in range(L):
        a, b = collect[n], collect[(n + 1) % L]
        on = a >= 0
        out[n] = bool(on.any()) and bool(np.all(b[on] == a[on])) and bool(((b >= 0) & ~on).any())
    return out


def reoptimise(instance: Instance, sp: StepPlan, *, sep: list[tuple[int, int, int, np.ndarray]] | None = None,
               max_iter: int = 3000, fixed: np.ndarray | None = None,
               fixed_durations: np.ndarray | None = None) -> Reoptimised:
    """Solve the convex program of the module docstring for ``sp``'s structure (Ipopt).

    ``sep`` are the separation rows (default :func:`separation_rows` of
    ``sp``). ``fixed`` ``(L, M)`` marks knots kept where they are and
    ``fixed_durations`` (NaN where free) steps kept as long as they are: a
    window solve, whose optimum is feasible for the whole program, so no
    better than the whole solve. CasADi builds the rows and Ipopt (the one
    in CasADi's wheel) solves them with exact derivatives. Returns the plan
    with the optimal positions (collecting UAVs exactly on their CPs), its
    durations by :func:`retime`, and Ipopt's status.
    """
    if sep is None:
        sep = separation_rows(instance, sp)
        if fixed is not None:  # rows only where something may move
            sep = [r for r in sep if not (fixed[r[2]].all() and fixed[(r[2] + 1) % sp.num_steps].all())]
    R, index, pinned, bs = _rows(instance, sp, sep, fixed, fixed_durations)
    S = max(instance.r_u2u, instance.r_u2b)
    L = sp.num_steps
    x0 = np.zeros(R.nv + L)
    for (t, m), i in index.items():
        x0[2 * i:2 * i + 2] = (sp.q[t, m] - bs) / S
    x0[R.nv:] = np.maximum(retime(instance, sp) * instance.v_max / S, 10 * R.eps)
    lbx = np.full(R.nv + L, -np.inf)
    lbx[R.nv:] = STEP_MIN * instance.v_max / S  # no step shrinks to nothing in the program (module docstring)
    x0[R.nv:] = np.maximum(x0[R.nv:], lbx[R.nv:])
    ubx = np.full(R.nv + L, np.inf)
    if fixed_durations is not None:
        hold = ~np.isnan(fixed_durations)
        val = np.where(hold, fixed_durations, 0.0) * instance.v_max / S
        lbx[R.nv:][hold] = ubx[R.nv:][hold] = x0[R.nv:][hold] = val[hold]
    opts = dict(IPOPT, max_iter=int(max_iter))
    xs, status, iters = _solve_casadi(R, x0, lbx, opts, ubx)
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        return Reoptimised(None, None, status, iters)
    q = np.array(sp.q, float)
    for (t, m), i in index.items():
        q[t, m] = bs + S * xs[2 * i:2 * i + 2]
    for (t, m), k in pinned.items():
        q[t, m] = instance.cp_xy[k]
    new = replace(sp, q=q)
    return Reoptimised(new, retime(instance, new), status, iters)
