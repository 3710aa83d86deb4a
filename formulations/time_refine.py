"""The exact refinement of a time-indexed plan: free waypoints and step durations with exact norms on Ipopt.

With a grid plan's discrete choices fixed, what is left is convex
(:func:`refine_exact`); its plan keeps the grid plan's structure, so it is a P1
plan whenever it passes the verifier, which every caller checks.
"""

from __future__ import annotations

import numpy as np

from formulations.time_grid import GridPlan, retime
from seamless.instance import Instance
from seamless.verify import DIST_TOL

__all__ = ["refine_exact", "REFINE_RANGE_MARGIN", "REFINE_SPEED_EPS"]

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
