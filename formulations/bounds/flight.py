r"""Flight bounds: min-max tours over the assignment, and ring occupancy.

Three ingredients share the tour MILP of :mod:`formulations.bounds.tours`:

``no-backhaul`` (valid for all four problems)
    Drop the backhaul. Every plan gives each UAV a closed path through the CPs it
    collects, and it does not fly while collecting, so
    ``T >= max_m (tour(C_m) / v_max + hover(C_m))`` for its assignment ``C``; the
    minimum over all partitions of the CPs among ``M`` UAVs (a UAV with one CP
    flies nothing) is a bound for every plan with any assignment. It ignores
    the backhaul entirely, so no stage or region structure is assumed.

``occupancy`` (P1; ``joint``: valid for all four, ``region``: for the region problems)
    The no-backhaul model plus *ring occupancy*: at every instant the backhaul
    graph is connected, so its breadth-first layers from the BS are non-empty up
    to the deepest; a UAV ``h`` hops out is within ``R_h = r_U2B + (h - 1) r_U2U``
    (ranges widened by ``LINK_TOL`` per link,
    :func:`formulations.bounds.common.ring_radii`), hence at least ``min(i, M)``
    UAVs are within ``R_i`` and at most ``M - i`` beyond it. This is the relay
    workload in radial form: a UAV beyond ``R_i`` needs ``i`` others nearer.
    Integrating over ``[0, T]``

    .. math::

        (M - i)\, T \ \ge\ \sum_m \big|\{t : \|q_m(t) - q_0\| > R_i\}\big|
        \ \ge\ \sum_{k:\ \|p_k\| - POS\_TOL > R_i} T_k \;+\; \sum_m \frac{L_i(\text{tour}_m)}{v_{max}},

    where ``L_i(a, b) = min(|ab|, o_a + o_b)``, ``o_a = max(|a - q_0| - R_i, 0)``, is
    the least length a path from ``a`` to ``b`` flies outside the disk
    ``D(q_0, R_i)`` (one that never enters it is at least ``|ab|`` long, one that
    does flies ``o_a`` before and ``o_b`` after; both are attained, so ``L_i`` is a
    metric): a UAV collecting a CP beyond ``R_i`` is beyond it for that hover, a
    UAV flying outside the disk is beyond it, and the two times are disjoint.
    The tour order of every UAV is the same in its own row and in these rows.

``p2-flight`` (P2, the stage model; ``joint`` or ``region``)
    In a stage plan ``T = sum tau_s + sum f_s``; UAVs move only in transitions
    (``||q_{m,s+1} - q_{m,s}|| <= v_max f_s``) and hover only in stages. So
    ``sum_s tau_s >= H_conf`` (:func:`formulations.stage_cuts.hover_conflict_bound`)
    and ``F = sum_s f_s`` satisfies the tour model with zero hovers: ``F >= tour_m``
    for every UAV (its path is flown within ``F``), and, since at every instant
    of a transition at most ``M - i`` UAVs are beyond ``R_i``,
    ``(M - i) F >= sum_m L_i(tour_m)``.
    Hence ``T >= H_conf + F_min``. In region mode without occupancy this is the
    stage MILP's ``H_conf + max_m TSP_m / v_max``.

Each result's value is the tour MILP's proven bound (its optimum when solved
to zero gap, else its best dual bound), never a heuristic value.
"""

from __future__ import annotations

import time

import numpy as np

from formulations.bounds.common import POS_TOL, Part, cp_distances_to_bs, hovers, ring_radii, visit_distances
from formulations.bounds.tours import Aggregate, ToursResult, solve_tours
from seamless.instance import Instance

__all__ = ["no_backhaul_bound", "occupancy_bound", "p2_flight_bound", "tour_model", "occupancy_rows"]

ALL4 = ("p1-joint", "p1-region", "p2-joint", "p2-region")


def occupancy_rows(instance: Instance, D: np.ndarray, with_hover: bool) -> list[Aggregate]:
    """The rows ``(M - i) T >= sum_m (L_i(tour_m) + hover beyond R_i)`` for ``i = 1..M-1`` (module docstring)."""
    M = instance.num_uavs
    R = ring_radii(instance)
    rho = cp_distances_to_bs(instance) - POS_TOL
    h = hovers(instance)
    rows = []
    for i in range(1, M):
        o = np.maximum(rho - R[i - 1], 0.0) / instance.v_max
        L = np.minimum(D, o[:, None] + o[None, :])
        g = np.where(rho > R[i - 1], h, 0.0) if with_hover else np.zeros(len(h))
        rows.append(Aggregate(c=float(M - i), w=L, g=g, name=f"beyond R_{i}"))
    return rows


def tour_model(instance: Instance, *, assignment: str, occupancy: bool, with_hover: bool,
               time_limit: float | None = None, threads: int | None = None) -> ToursResult:
    """Solve the tour MILP of one variant (module docstring)."""
    D = visit_distances(instance.cp_xy) / instance.v_max
    hover = hovers(instance) if with_hover else np.zeros(instance.num_cps)
    aggs = occupancy_rows(instance, D, with_hover) if occupancy else []
    fixed = [int(cp.uav) for cp in instance.cps] if assignment == "region" else None
    return solve_tours(D, hover, instance.num_uavs, fixed=fixed, aggregates=tuple(aggs),
                       time_limit=time_limit, threads=threads, xy=instance.cp_xy - np.asarray(instance.bs, float))


def _part(name: str, res: ToursResult, valid_for, t0: float, extra: float = 0.0, note: str = "") -> Part:
    detail = (f"{res.status}; bound {res.bound:.3f}, best point {res.upper if res.upper is None else round(res.upper, 3)}; "
              f"{res.rounds} rounds, {res.cuts} cuts; " + "; ".join(res.notes) + (f"; {note}" if note else ""))
    return Part(name=name, value=float(res.bound + extra), proven=True, wall_s=time.perf_counter() - t0,
                valid_for=tuple(valid_for), optimal=res.optimal, detail=detail)


def no_backhaul_bound(instance: Instance, *, time_limit: float | None = None, threads: int | None = None) -> Part:
    """The no-backhaul relaxation solved exactly (module docstring): valid for all four problems."""
    t0 = time.perf_counter()
    res = tour_model(instance, assignment="joint", occupancy=False, with_hover=True,
                     time_limit=time_limit, threads=threads)
    return _part("no-backhaul", res, ALL4, t0)


def occupancy_bound(instance: Instance, *, assignment: str = "joint", time_limit: float | None = None,
                    threads: int | None = None) -> Part:
    """Tours with ring occupancy (module docstring).

    ``joint``: valid for all four problems; ``region`` (every CP by its owner):
    for ``p1-region`` and ``p2-region``.
    """
    t0 = time.perf_counter()
    res = tour_model(instance, assignment=assignment, occupancy=True, with_hover=True,
                     time_limit=time_limit, threads=threads)
    return _part(f"occupancy-{assignment}", res, ALL4 if assignment == "joint" else ("p1-region", "p2-region"), t0)


def p2_flight_bound(instance: Instance, *, assignment: str = "region", occupancy: bool = True,
                    time_limit: float | None = None, threads: int | None = None,
                    hover_bound: float | None = None) -> Part:
    """``H_conf + F_min`` for the stage model (module docstring): ``p2-joint`` / ``p2-region``.

    ``hover_bound`` is a proven bound on the total stage hover (default: the
    stage MILP's :func:`formulations.stage_cuts.hover_conflict_bound`).
    """
    from formulations.stage_cuts import hover_conflict_bound

    t0 = time.perf_counter()
    h = hover_conflict_bound(instance, assignment) if hover_bound is None else float(hover_bound)
    res = tour_model(instance, assignment=assignment, occupancy=occupancy, with_hover=False,
                     time_limit=time_limit, threads=threads)
    valid = ("p2-joint", "p2-region") if assignment == "joint" else ("p2-region",)
    return _part(f"p2-flight-{assignment}", res, valid, t0, extra=h, note=f"H_conf {h:.3f} s + flight {res.bound:.3f} s")
