r"""Convex refinement of a stage plan's continuous part (MODEL.md sections 6 and 8).

A stage plan (the paper's P2) makes discrete choices: the cyclic sequence of
``S`` stages and the ``(uav, cp)`` pairs each serves (hence every stage length
``tau_s = max hover of its served CPs``, eqs. 23-25), the assignment, and the
spanning tree of every transition ``s -> s+1``. With those fixed, what is left
is the UAV positions ``q_{m,s}`` and the flight times ``f_s``:

.. math::

    \min_{q, f}\ & \sum_s \tau_s + \sum_s f_s \\
    \text{s.t. } & q_{m,s} = p_k
        && \text{every served } (m, k) \text{ at stage } s
        \quad \text{(eq. 26 with } \epsilon = 0\text{)} \\
    & \|q_{m,s+1} - q_{m,s}\| \le v_{max} f_s,\ f_s \ge 0
        && \text{every } m, s \text{ (cyclic; eqs. 15, 21-22)} \\
    & \|q_{i,t} - q_{j,t}\| \le r_{ij},\ t \in \{s, s+1\}
        && \text{every edge } (i, j) \text{ of the tree of transition } s \\
    & && \text{(eqs. 11-13, 19-20 with Proposition 1; MODEL.md section 6)}

with node 0 the BS (fixed at ``q_0``), node ``m + 1`` UAV ``m``, ``r_ij =
r_u2b`` on a BS edge and ``r_u2u`` otherwise. Every constraint is a second-order
cone or linear, and the objective is linear: the problem is convex.

Smooth form and global optimality
---------------------------------
Ipopt needs twice-differentiable constraints, and a norm is not
differentiable where its argument vanishes (a UAV that does not move). In
scaled units (below, ``v_max = 1``) the rows are:

* ranges: ``||q_i - q_j||^2 <= r_ij^2``, a convex quadratic;
* speed: ``(||q_{m,s+1} - q_{m,s}||^2 + eps^2) / f_s - f_s <= 0`` on the domain
  ``f_s > 0`` (Ipopt's interior point keeps the bound ``f_s >= 0`` strictly).
  ``||d||^2 / f`` is the perspective of ``||d||^2`` and ``eps^2 / f`` is convex
  for ``f > 0``, so the row function is **convex**, and smooth on its
  domain. The row is equivalent to ``sqrt(||d||^2 + eps^2) <= f``, which lies
  between ``||d|| <= f`` and ``||d|| + eps <= f``: a restriction of the exact
  cone by at most ``eps`` (``speed_eps``, default ``SPEED_EPS = 1e-4`` m,
  i.e. at most ``3.3e-6`` s per flight at 30 m/s). The smoothing keeps
  ``f_s >= eps > 0``, away from the cone's apex. Ipopt must not relax the
  bound ``f_s >= 0`` (``bound_relax_factor = 0``): at ``f_s < 0`` the row
  would read as satisfied.
* ``keep_d_safe`` rows are linear.

Every row function is convex on the domain and the objective is linear, so
the problem is convex and every KKT point is a global optimum: at a KKT
point ``x*`` with multipliers ``lambda >= 0`` and any feasible ``y``,
``c . (y - x*) = -sum_i lambda_i grad g_i(x*) . (y - x*) >= -sum_i lambda_i
(g_i(y) - g_i(x*)) >= 0`` (convexity, ``g_i(y) <= 0`` and complementarity).
The optimal *value* is unique; the positions need not be (a UAV that is not
the bottleneck of any transition may sit anywhere feasible).

Why not the squared cone ``||d||^2 <= f^2``: its row function is not convex
(the Lagrangian Hessian is indefinite, so Ipopt regularises it), and its
gradient vanishes at the apex ``d = 0, f = 0``, which is where the optimum
lies whenever two consecutive stages may merge (every UAV stays put).
On PMTP plans that form made both Ipopt versions stall or report feasible
problems infeasible; the convex perspective form above solves all of them
in a few dozen iterations.

Scaling
-------
Positions are measured from the BS in units of ``L = max(r_u2u, r_u2b)``,
flight times in units of ``L / v_max``; every variable, row and gradient is
then of order one, and ``tol`` means the same on every instance. The
solver's objective is converted back to seconds.

Safety margins
--------------
Ipopt satisfies a row only to its tolerance. The model shrinks every range by
``range_margin`` (default ``RANGE_MARGIN = 1e-4`` m, a tenth of the
verifier's ``DIST_TOL``), so the returned positions keep the true ranges
although the rows hold only to about ``1e-9 L``. The speed limit needs no
margin: the returned plan's flight times are recomputed from its positions
(``StagePlan.flights``), so they keep it exactly, and served positions are
copied from the CPs, so they are exact. ``completion_time`` is always the
recomputed ``StagePlan.completion_time`` of the refined plan, never the
solver's objective (which can differ by the tolerance and, on a failed
solve, by anything).

Separation (``d_safe``, eqs. 14 and 27) is not convex and is not modelled by
default. ``keep_d_safe=True`` adds a convex *restriction* at the stage
positions: for every stage and every pair of UAVs ``i, j`` not both at served
CPs, ``(q_{i,s} - q_{j,s}) . u_{ij,s} >= d_safe + range_margin`` with
``u_{ij,s}`` the unit vector between the input positions. Since
``(q_i - q_j) . u <= ||q_i - q_j||``, it implies the true separation at the
stages, and the input positions satisfy it wherever they kept ``d_safe``.
Two UAVs can still pass closer than ``d_safe`` *during* a transition
(MODEL.md section 6); no option here models that. Every refined plan is
therefore put through the verifier; its report is part of the result, and a
plan that breaks ``d_safe`` (or anything else) says so there: the caller
decides whether to repair it or not count it.

Backends
--------
``"casadi"`` (the main one) writes the rows as CasADi expressions and calls the
Ipopt that ships in the CasADi wheel through ``nlpsol``; CasADi's automatic
differentiation gives exact first and second derivatives. ``"cyipopt"`` hands
Ipopt (Debian's library, through cyipopt) the same rows with exact,
hand-derived gradients, Jacobian and Hessian (``_HandCodedRows``), assembled
over fixed sparsity patterns. The two share the rows (the constraint
families below) and the Ipopt options (:func:`ipopt_options`), but no
derivative code, so their agreement also checks the derivatives.
"""

from __future__ import annotations

import ctypes
import functools
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan
from seamless.verify import DIST_TOL, Report, verify

__all__ = [
    "BACKENDS",
    "RANGE_MARGIN",
    "RefineResult",
    "SPEED_EPS",
    "SpeedRows",
    "RangeRows",
    "LinearRows",
    "ConvexModel",
    "refine",
    "build_model",
    "served_positions",
    "speed_limit",
    "tree_in_range",
    "stage_separation",
    "ipopt_options",
    "solver_version",
]

BACKENDS = ("casadi", "cyipopt")
RANGE_MARGIN = 1e-4
"""Metres by which the model shrinks every range (and widens ``d_safe``)."""
SPEED_EPS = 1e-4
"""Smoothing of the speed rows (m); see the module docstring."""

DEFAULT_MAX_ITER = 3000
_NO_BOUND = 1e20  # Ipopt's infinity


# -- results ----------------------------------------------------------------
@dataclass(frozen=True)
class RefineResult:
    """The refined stage plan and how the solve went.

    Attributes
    ----------
    stage_plan
        The refined stage plan: the input's stages, serve pairs, trees,
        assignment and method (``"<method>+refine"``), with new positions.
        On a failed solve, the solver's last iterate (check ``success`` and
        ``report``).
    completion_time
        ``stage_plan.completion_time(instance)``, recomputed with exact norms.
    objective
        The solver's objective, ``sum tau_s + sum f_s`` (s).
    status
        Ipopt's return status (``"Solve_Succeeded"``, ...), the same names for
        both backends.
    success
        Ipopt converged (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``).
    iterations
        Ipopt iterations.
    wall_s
        Seconds spent building, solving and rebuilding the plan (verification
        excluded).
    backend
        ``"casadi"`` or ``"cyipopt"``.
    solver_version
        E.g. ``"casadi 3.8.2, Ipopt 3.14.19"``.
    input_completion_time
        The input stage plan's completion time, with every served UAV moved
        onto its CP (as the model does).
    report
        The verifier's report on ``stage_plan`` (``None`` with ``verify_plan=False``).
    """

    stage_plan: StagePlan
    completion_time: float
    objective: float
    status: str
    success: bool
    iterations: int
    wall_s: float
    backend: str
    solver_version: str
    input_completion_time: float = float("nan")
    report: Report | None = None

    @property
    def feasible(self) -> bool:
        """The refined plan passes the verifier (``False`` if it was not run)."""
        return self.report is not None and self.report.feasible

    @property
    def improvement(self) -> float:
        """``(input - refined) / input`` completion time."""
        if not self.input_completion_time > 0:
            return 0.0
        return (self.input_completion_time - self.completion_time) / self.input_completion_time


# -- the model --------------------------------------------------------------
@dataclass(frozen=True)
class SpeedRows:
    """Rows ``(||z_a - z_b||^2 + eps^2) / f - f <= 0`` (``f > 0``) in scaled units.

    ``z_p`` is the position of point ``p`` (point ``s M + m`` is UAV ``m`` at
    stage ``s``); ``f`` is the flight index, ``eps`` the smoothing (scaled).

    Attributes
    ----------
    a, b, f
        ``(n,)`` integer arrays.
    eps
        The smoothing ``epsilon / L``.
    what
        One short label per row, for people.
    """

    a: np.ndarray
    b: np.ndarray
    f: np.ndarray
    eps: float
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class RangeRows:
    """Rows ``||z_a - z_b||^2 <= hi`` in scaled units (point ``-1`` is the BS, the origin)."""

    a: np.ndarray
    b: np.ndarray
    hi: np.ndarray
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class LinearRows:
    """Rows ``u . (z_a - z_b) >= lo`` in scaled units (points as in :class:`RangeRows`)."""

    a: np.ndarray
    b: np.ndarray
    u: np.ndarray
    lo: np.ndarray
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class ConvexModel:
    """The refinement problem in scaled units, backend-neutral.

    Variables ``x = (z_0, ..., z_{SM-1}, f_0, ..., f_{S-1})``: point ``p = s M +
    m`` occupies ``x[2p], x[2p+1]``; flight ``s`` is ``x[2SM + s]``. The
    objective is ``sum tau_s + time_unit * sum f_s`` (s). Rows are ordered
    speed, range, linear.

    Attributes
    ----------
    num_stages, num_uavs
        ``S`` and ``M``.
    length_unit, time_unit
        ``L`` (m) and ``L / v_max`` (s).
    origin
        The BS (m): positions are ``origin + L z``.
    tau
        ``(S,)`` stage lengths (s).
    x0, lb, ub
        Start point and variable bounds (served positions have ``lb = ub``).
    speed, ranges, linear
        The rows.
    """

    num_stages: int
    num_uavs: int
    length_unit: float
    time_unit: float
    origin: np.ndarray
    tau: np.ndarray
    x0: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    speed: SpeedRows
    ranges: RangeRows
    linear: LinearRows

    @property
    def num_points(self) -> int:
        return self.num_stages * self.num_uavs

    @property
    def num_vars(self) -> int:
        return 2 * self.num_points + self.num_stages

    @property
    def num_rows(self) -> int:
        return len(self.speed) + len(self.ranges) + len(self.linear)

    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(cl, cu)`` of the rows in order (speed, range, linear)."""
        ns, nr, nl = len(self.speed), len(self.ranges), len(self.linear)
        cl = np.concatenate([np.full(ns + nr, -_NO_BOUND), self.linear.lo])
        cu = np.concatenate([np.zeros(ns), self.ranges.hi, np.full(nl, _NO_BOUND)])
        return cl, cu

    def objective_seconds(self, x: np.ndarray) -> float:
        return float(self.tau.sum() + self.time_unit * x[2 * self.num_points :].sum())

    def positions(self, x: np.ndarray) -> np.ndarray:
        """``(S, M, 2)`` positions in metres."""
        z = np.asarray(x[: 2 * self.num_points], dtype=float).reshape(self.num_stages, self.num_uavs, 2)
        return self.origin + self.length_unit * z


def _point(s: int, m: int, M: int) -> int:
    return s * M + m


def _node_point(node: int, s: int, M: int) -> int:
    """Point of tree node ``node`` (0 = BS -> -1) at stage ``s``."""
    return -1 if node == 0 else _point(s, node - 1, M)


# -- input checks -------------------------------------------------------------
def _check_structure(instance: Instance, plan: StagePlan) -> None:
    """Raise :class:`InputError` for a stage plan that cannot be refined."""
    if not isinstance(plan, StagePlan):
        raise InputError("stage_plan", type(plan).__name__, "expected a StagePlan (MODEL.md section 6)")
    M, K = instance.num_uavs, instance.num_cps
    if not plan.stages:
        raise InputError("stages", (), "a stage plan needs at least one stage")
    for s, st in enumerate(plan.stages):
        if st.xy.shape != (M, 2):
            raise InputError(f"stages[{s}].xy", f"<shape {st.xy.shape}>", f"expected {M} positions (M, 2)")
        if not np.all(np.isfinite(st.xy)):
            raise InputError(f"stages[{s}].xy", st.xy.tolist(), "positions must be finite")
        at: dict[int, int] = {}
        for m, k in st.serve:
            if not 0 <= m < M:
                raise InputError(f"stages[{s}].serve", (m, k), f"no such UAV; UAVs are 0..{M - 1}")
            if not 0 <= k < K:
                raise InputError(f"stages[{s}].serve", (m, k), f"no such CP; CPs are 0..{K - 1}")
            if m in at and instance.cps[at[m]].xy != instance.cps[k].xy:
                raise InputError(
                    f"stages[{s}].serve", st.serve,
                    f"UAV {m} serves CPs {at[m]} and {k}, at different places, in one stage",
                )
            at[m] = k
        if not st.tree:
            raise InputError(
                f"stages[{s}].tree", (),
                f"no tree for the transition {s} -> {(s + 1) % len(plan.stages)}: refinement keeps "
                "every transition's spanning tree fixed, so every stage needs one (MODEL.md section 6)",
            )
        edges = set()
        for i, j in st.tree:
            if not (0 <= i <= M and 0 <= j <= M) or i == j:
                raise InputError(
                    f"stages[{s}].tree", st.tree,
                    f"edge ({i}, {j}) is not a link between two of the nodes 0 (BS) .. {M}",
                )
            edges.add((min(i, j), max(i, j)))
        if len(edges) != M or not _spans(M + 1, edges):
            raise InputError(
                f"stages[{s}].tree", st.tree,
                f"not a spanning tree of the BS and the {M} UAVs (nodes 0..{M}, {M} distinct edges)",
            )


def _spans(n: int, edges: set[tuple[int, int]]) -> bool:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in edges:
        parent[find(i)] = find(j)
    return len({find(a) for a in range(n)}) == 1


# -- constraint families ---------------------------------------------------------
def served_positions(instance: Instance, plan: StagePlan) -> dict[tuple[int, int], np.ndarray]:
    """Fixed positions: ``q_{m,s} = p_k`` for every served ``(m, k)`` at stage ``s``.

    The paper's eq. (26) with ``epsilon = 0`` (MODEL.md section 6). The model
    enforces it as equal lower and upper variable bounds, which Ipopt removes
    from the problem (``fixed_variable_treatment = make_parameter``).

    Returns
    -------
    dict
        ``(s, m) -> p_k`` (m).
    """
    cp = instance.cp_xy
    return {(s, m): cp[k] for s, st in enumerate(plan.stages) for m, k in st.serve}


def speed_limit(num_stages: int, num_uavs: int, eps: float) -> SpeedRows:
    """Rows ``sqrt(||q_{m,s+1} - q_{m,s}||^2 + eps^2) <= v_max f_s`` for every ``m, s`` (cyclic).

    Eq. (15) on the straight flight of transition ``s -> s+1``, with the
    synchronised arrival of eqs. (21)-(22): ``f_s`` bounds every UAV's
    flight time (MODEL.md section 6). Written in the convex, smooth form
    ``(||d||^2 + eps^2) / f_s - f_s <= 0`` on ``f_s > 0`` (module docstring);
    in scaled units ``v_max = 1``. The smoothing ``eps`` (scaled) restricts
    the exact cone by at most ``eps``. A one-stage plan has no flight and
    gets no row (its ``f_0`` goes to its bound 0).
    """
    S, M = num_stages, num_uavs
    a, b, f, what = [], [], [], []
    for s in range(S):
        t = (s + 1) % S
        if t == s:
            continue
        for m in range(M):
            a.append(_point(t, m, M)), b.append(_point(s, m, M)), f.append(s)
            what.append(f"speed: UAV {m}, flight {s} -> {t}")
    return SpeedRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(f, dtype=int), float(eps), tuple(what))


def tree_in_range(
    instance: Instance,
    plan: StagePlan,
    fixed: dict[tuple[int, int], np.ndarray],
    length_unit: float,
    margin: float = RANGE_MARGIN,
) -> RangeRows:
    """Rows ``||q_{i,t} - q_{j,t}||^2 <= (r_ij - margin)^2`` for every tree edge, ``t = s, s+1``.

    The backhaul of eqs. (11)-(13), discretised as in eqs. (19)-(20): by
    Proposition 1 (MODEL.md section 6) a transition keeps the backhaul at
    every instant when its tree's edges are in range at both of its ends.
    Node 0 is the BS (the origin), node ``m + 1`` UAV ``m``; ``r_ij`` is
    ``r_u2b`` on a BS edge, ``r_u2u`` otherwise, shrunk by ``margin`` (m).

    An edge whose two ends are both fixed (the BS or served CPs) is a
    constant: it gets no row if it is in range (to ``DIST_TOL``), and raises
    :class:`InputError` if not, since no refinement can mend it.
    """
    S, M = len(plan.stages), instance.num_uavs
    bs = np.asarray(instance.bs, dtype=float)
    a, b, hi, what, seen = [], [], [], [], set()
    for s, st in enumerate(plan.stages):
        for i, j in st.tree:
            i, j = min(i, j), max(i, j)
            r = instance.range_between(i, j)
            for t in (s, (s + 1) % S):
                if (t, i, j) in seen:
                    continue  # the same edge at the same stage from the neighbouring transition
                seen.add((t, i, j))
                ends = [bs if n == 0 else fixed.get((t, n - 1)) for n in (i, j)]
                if ends[0] is not None and ends[1] is not None:
                    d = float(np.linalg.norm(ends[0] - ends[1]))
                    if d > r + DIST_TOL:
                        raise InputError(
                            f"stages[{s}].tree", st.tree,
                            f"edge ({i}, {j}) joins two fixed points (the BS or served CPs) {d:.3f} m "
                            f"apart at stage {t}, beyond its range {r} m: no refinement can mend it",
                        )
                    continue
                a.append(_node_point(i, t, M)), b.append(_node_point(j, t, M))
                hi.append(((r - margin) / length_unit) ** 2)
                what.append(f"range: edge ({i}, {j}) of tree {s} at stage {t}")
    return RangeRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(hi, dtype=float), tuple(what))


def stage_separation(
    instance: Instance,
    plan: StagePlan,
    fixed: dict[tuple[int, int], np.ndarray],
    length_unit: float,
    margin: float = RANGE_MARGIN,
) -> LinearRows:
    """Rows ``(q_{i,s} - q_{j,s}) . u_{ij,s} >= d_safe + margin`` (``keep_d_safe``).

    Eq. (14) at the stage positions (the paper's eq. 27), linearised around
    the input positions ``qbar`` (served UAVs moved onto their CPs):
    ``u_{ij,s} = (qbar_{i,s} - qbar_{j,s}) / ||qbar_{i,s} - qbar_{j,s}||``. A
    convex restriction, since ``(q_i - q_j) . u <= ||q_i - q_j||``. Pairs with
    both UAVs at served CPs are constants and get no row (the verifier
    judges them). Two UAVs at the same input position give no direction:
    :class:`InputError`.
    """
    M = instance.num_uavs
    a, b, u, what = [], [], [], []
    for s, st in enumerate(plan.stages):
        q = np.array([fixed.get((s, m), st.xy[m]) for m in range(M)])
        for i in range(M):
            for j in range(i + 1, M):
                if (s, i) in fixed and (s, j) in fixed:
                    continue
                d = q[i] - q[j]
                n = float(np.linalg.norm(d))
                if n < 1e-9:
                    raise InputError(
                        f"stages[{s}].xy", st.xy.tolist(),
                        f"UAVs {i} and {j} are at the same position: the linearised d_safe row "
                        "(keep_d_safe) needs a direction between them",
                    )
                a.append(_point(s, i, M)), b.append(_point(s, j, M)), u.append(d / n)
                what.append(f"d_safe: UAVs {i}, {j} at stage {s}")
    lo = np.full(len(a), (instance.d_safe + margin) / length_unit)
    return LinearRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(u, dtype=float).reshape(-1, 2),
                      lo, tuple(what))


def build_model(
    instance: Instance,
    plan: StagePlan,
    *,
    keep_d_safe: bool = False,
    range_margin: float = RANGE_MARGIN,
    speed_eps: float = SPEED_EPS,
) -> ConvexModel:
    """The refinement problem of the module docstring, in scaled units.

    Raises
    ------
    InputError
        For a stage plan that cannot be refined (no stages, a missing or
        non-spanning tree, a tree edge between two fixed points out of range,
        conflicting served positions, coincident UAVs with ``keep_d_safe``).
    """
    _check_structure(instance, plan)
    S, M = len(plan.stages), instance.num_uavs
    L = max(instance.r_u2u, instance.r_u2b)
    origin = np.asarray(instance.bs, dtype=float)
    fixed = served_positions(instance, plan)

    q0 = np.array([[fixed.get((s, m), st.xy[m]) for m in range(M)] for s, st in enumerate(plan.stages)])
    z0 = (q0 - origin) / L  # (S, M, 2)
    eps = speed_eps / L
    f0 = np.sqrt(((np.roll(z0, -1, axis=0) - z0) ** 2).sum(axis=2) + eps**2).max(axis=1)
    n_pos = 2 * S * M
    lb = np.concatenate([np.full(n_pos, -_NO_BOUND), np.zeros(S)])
    ub = np.full(n_pos + S, _NO_BOUND)
    for (s, m), p in fixed.items():
        k = 2 * _point(s, m, M)
        lb[k : k + 2] = ub[k : k + 2] = (p - origin) / L
    linear = (
        stage_separation(instance, plan, fixed, L, range_margin)
        if keep_d_safe
        else LinearRows(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)), np.zeros(0))
    )
    return ConvexModel(
        num_stages=S,
        num_uavs=M,
        length_unit=L,
        time_unit=L / instance.v_max,
        origin=origin,
        tau=plan.hovers(instance),
        x0=np.concatenate([z0.reshape(-1), f0]),
        lb=lb,
        ub=ub,
        speed=speed_limit(S, M, eps),
        ranges=tree_in_range(instance, plan, fixed, L, range_margin),
        linear=linear,
    )


# -- solver settings -------------------------------------------------------------
def ipopt_options(tol: float, max_iter: int) -> dict[str, Any]:
    """The Ipopt options both backends use.

    ``tol`` bounds Ipopt's scaled overall error and, absolutely, the primal
    and dual infeasibility and the complementarity (``constr_viol_tol``,
    ``dual_inf_tol``, ``compl_inf_tol``), in the model's scaled units. The
    options whose defaults differ between Ipopt versions (``honor_original_bounds``
    is ``yes`` in 3.11 and ``no`` in 3.14), or that matter for agreement, are
    set explicitly.
    """
    return {
        "tol": tol,
        "constr_viol_tol": tol,
        "dual_inf_tol": tol,
        "compl_inf_tol": tol,
        "acceptable_tol": max(tol, 1e-7),
        "max_iter": int(max_iter),
        "mu_strategy": "monotone",
        "nlp_scaling_method": "gradient-based",
        "fixed_variable_treatment": "make_parameter",
        "bound_relax_factor": 0.0,  # keep f_s > 0 strictly: the speed rows' domain
        "honor_original_bounds": "yes",  # the default of Ipopt 3.11, not of 3.14
        "hessian_approximation": "exact",
        "linear_solver": "mumps",
        "print_level": 0,
        "sb": "yes",
    }


_STATUS = {
    0: "Solve_Succeeded",
    1: "Solved_To_Acceptable_Level",
    2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small",
    4: "Diverging_Iterates",
    5: "User_Requested_Stop",
    6: "Feasible_Point_Found",
    -1: "Maximum_Iterations_Exceeded",
    -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation",
    -4: "Maximum_CpuTime_Exceeded",
    -10: "Not_Enough_Degrees_Of_Freedom",
    -11: "Invalid_Problem_Definition",
    -12: "Invalid_Option",
    -13: "Invalid_Number_Detected",
    -100: "Unrecoverable_Exception",
    -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory",
    -199: "Internal_Error",
}
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class _Solution:
    x: np.ndarray
    status: str
    iterations: int


@functools.cache
def solver_version(backend: str) -> str:
    """The backend's and its Ipopt's versions, e.g. ``"casadi 3.8.2, Ipopt 3.14.19"``."""
    if backend == "casadi":
        import casadi

        ipopt = "unknown"
        try:  # Ipopt >= 3.14 exports GetIpoptVersion; the wheel ships its libipopt
            lib = ctypes.CDLL(os.path.join(os.path.dirname(casadi.__file__), "libipopt.so"))
            v = [ctypes.c_int() for _ in range(3)]
            lib.GetIpoptVersion(*(ctypes.byref(c) for c in v))
            ipopt = ".".join(str(c.value) for c in v)
        except (OSError, AttributeError):
            pass
        return f"casadi {casadi.__version__}, Ipopt {ipopt}"
    if backend == "cyipopt":
        import cyipopt

        ipopt = ".".join(str(c) for c in getattr(cyipopt, "IPOPT_VERSION", ())) or "unknown"
        return f"cyipopt {cyipopt.__version__}, Ipopt {ipopt}"
    raise InputError("backend", backend, f"unknown backend; known: {', '.join(BACKENDS)}")


# -- backend 1: CasADi + Ipopt ---------------------------------------------------
def _solve_casadi(model: ConvexModel, options: dict[str, Any]) -> _Solution:
    import casadi as ca

    P = model.num_points
    x = ca.SX.sym("x", model.num_vars)
    zero = ca.SX.zeros(2, 1)

    def z(p: int) -> ca.SX:
        return zero if p < 0 else x[2 * p : 2 * p + 2]

    rows = []
    sp = model.speed
    for a, b, f in zip(sp.a, sp.b, sp.f):
        fs = x[2 * P + int(f)]
        rows.append((ca.sumsqr(z(int(a)) - z(int(b))) + sp.eps**2) / fs - fs)
    for a, b in zip(model.ranges.a, model.ranges.b):
        rows.append(ca.sumsqr(z(int(a)) - z(int(b))))
    for a, b, u in zip(model.linear.a, model.linear.b, model.linear.u):
        rows.append(ca.dot(ca.DM(u), z(int(a)) - z(int(b))))
    g = ca.vertcat(*rows) if rows else ca.SX.zeros(0, 1)
    solver = ca.nlpsol(
        "refine", "ipopt", {"x": x, "f": ca.sum1(x[2 * P :]), "g": g},
        {"print_time": False, "error_on_fail": False, **{f"ipopt.{k}": v for k, v in options.items()}},
    )
    cl, cu = model.row_bounds()
    out = solver(x0=model.x0, lbx=model.lb, ubx=model.ub, lbg=cl, ubg=cu)
    stats = solver.stats()
    return _Solution(
        x=np.array(out["x"], dtype=float).reshape(-1),
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
    )


# -- backend 2: cyipopt on the system's Ipopt, hand-coded derivatives --------------
class _HandCodedRows:
    """The rows with exact, hand-derived first and second derivatives (the cyipopt interface).

    With ``d = z_a - z_b``, ``r2 = ||d||^2 + eps^2``:

    * speed ``g = r2 / f - f`` (``f > 0``): ``dg/dz_a = 2 d / f = -dg/dz_b``,
      ``dg/df = -r2 / f^2 - 1``; Hessian ``(2 / f) [[I, -I], [-I, I]]`` in
      ``(z_a, z_b)``, ``-+ 2 d / f^2`` between ``z_a`` (``z_b``) and ``f``,
      ``2 r2 / f^3`` in ``(f, f)``;
    * range ``g = ||d||^2``: ``dg/dz_a = 2 d = -dg/dz_b``; Hessian
      ``2 [[I, -I], [-I, I]]`` (only the blocks of ends that are not the BS,
      which is the origin);
    * linear ``g = u . d``: ``dg/dz_a = u = -dg/dz_b``; no Hessian.

    The objective ``sum f`` is linear, so the Lagrangian Hessian is
    ``sum_c lambda_c Hess g_c``; its lower triangle is assembled over a fixed
    pattern of unique entries (duplicates summed here, not left to Ipopt).
    """

    def __init__(self, model: ConvexModel) -> None:
        n, P = model.num_vars, model.num_points
        self.n, self.P = n, P
        self.sp, self.rg, self.ln = model.speed, model.ranges, model.linear
        ns, nr, nl = len(self.sp), len(self.rg), len(self.ln)
        self.m = ns + nr + nl
        self.iterations = 0
        self.grad_f = np.zeros(n)
        self.grad_f[2 * P :] = 1.0

        jr, jc = [], []  # Jacobian pattern in the order jacobian() fills it
        for c, (a, b, f) in enumerate(zip(self.sp.a, self.sp.b, self.sp.f)):
            jr += [c] * 5
            jc += [2 * a, 2 * a + 1, 2 * b, 2 * b + 1, 2 * P + f]
        for c, (a, b) in enumerate(zip(self.rg.a, self.rg.b)):
            for p in (a, b):
                if p >= 0:
                    jr += [ns + c] * 2
                    jc += [2 * p, 2 * p + 1]
        for c, (a, b) in enumerate(zip(self.ln.a, self.ln.b)):
            for p in (a, b):
                if p >= 0:
                    jr += [ns + nr + c] * 2
                    jc += [2 * p, 2 * p + 1]
        self.jac_rows, self.jac_cols = np.array(jr, dtype=int), np.array(jc, dtype=int)

        # Hessian contributions: key i * n + j (i >= j), row, kind, sign, coordinate
        #   kind 0: range, value 2 sign; 1: speed z-z, 2 sign / f; 2: speed z-f, -2 sign d_t / f^2;
        #   3: speed f-f, 2 r2 / f^3
        keys, rows, kind, sign, coord = [], [], [], [], []

        def add(key: int, row: int, k: int, sg: float = 1.0, t: int = 0) -> None:
            keys.append(key), rows.append(row), kind.append(k), sign.append(sg), coord.append(t)

        for c, (a, b, f) in enumerate(zip(self.sp.a, self.sp.b, self.sp.f)):
            ends = ((a, 1.0), (b, -1.0))
            fk = 2 * P + f
            for t in (0, 1):
                for pi, si in ends:
                    for pj, sj in ends:
                        gi, gj = 2 * pi + t, 2 * pj + t
                        if gi >= gj:
                            add(gi * n + gj, c, 1, si * sj)
                for pi, si in ends:
                    add(fk * n + 2 * pi + t, c, 2, si, t)  # f comes after every position
            add(fk * n + fk, c, 3)
        for c, (a, b) in enumerate(zip(self.rg.a, self.rg.b)):
            ends = [(p, sg) for p, sg in ((a, 1.0), (b, -1.0)) if p >= 0]
            for t in (0, 1):
                for pi, si in ends:
                    for pj, sj in ends:
                        gi, gj = 2 * pi + t, 2 * pj + t
                        if gi >= gj:
                            add(gi * n + gj, ns + c, 0, si * sj)
        self.hess_keys, slot = np.unique(np.array(keys, dtype=int), return_inverse=True)
        self._slot = slot.reshape(-1)
        self._h_row = np.array(rows, dtype=int)
        self._h_kind = np.array(kind, dtype=int)
        self._h_sign = np.array(sign, dtype=float)
        self._h_coord = np.array(coord, dtype=int)
        self._h_sprow = np.where(self._h_kind > 0, self._h_row, 0)  # speed row index (0 where unused)

    def _d(self, x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # point -1 (the BS, the origin) reads a zero row appended after the P points
        z = np.vstack([np.asarray(x[: 2 * self.P], dtype=float).reshape(-1, 2), np.zeros((1, 2))])
        return z[np.where(a < 0, self.P, a)] - z[np.where(b < 0, self.P, b)]

    def _speed_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self._d(x, self.sp.a, self.sp.b)
        f = np.asarray(x, dtype=float)[2 * self.P + self.sp.f]
        return d, f, (d**2).sum(axis=1) + self.sp.eps**2

    # -- the cyipopt problem interface
    def objective(self, x: np.ndarray) -> float:
        return float(self.grad_f @ x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.grad_f

    def constraints(self, x: np.ndarray) -> np.ndarray:
        d, f, r2 = self._speed_terms(x)
        dr = self._d(x, self.rg.a, self.rg.b)
        dl = self._d(x, self.ln.a, self.ln.b)
        return np.concatenate([r2 / f - f, (dr**2).sum(axis=1), (self.ln.u * dl).sum(axis=1)])

    def jacobianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.jac_rows, self.jac_cols

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        d, f, r2 = self._speed_terms(x)
        w = 2 * d / f[:, None]
        out = [np.column_stack([w, -w, -r2 / f**2 - 1.0]).reshape(-1)]
        dr = self._d(x, self.rg.a, self.rg.b)
        out += [2 * sg * di for di, a, b in zip(dr, self.rg.a, self.rg.b) for p, sg in ((a, 1), (b, -1)) if p >= 0]
        out += [sg * u for u, a, b in zip(self.ln.u, self.ln.a, self.ln.b) for p, sg in ((a, 1), (b, -1)) if p >= 0]
        return np.concatenate([np.asarray(v, dtype=float).reshape(-1) for v in out])

    def hessianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.hess_keys // self.n, self.hess_keys % self.n

    def hessian(self, x: np.ndarray, lagrange: np.ndarray, obj_factor: float) -> np.ndarray:
        lam = np.asarray(lagrange, dtype=float)[self._h_row]
        coef = 2.0 * self._h_sign
        if len(self.sp):
            d, f, r2 = self._speed_terms(x)
            r, k = self._h_sprow, self._h_kind
            fr = f[r]
            coef = np.select(
                [k == 1, k == 2, k == 3],
                [2.0 * self._h_sign / fr, -2.0 * self._h_sign * d[r, self._h_coord] / fr**2, 2.0 * r2[r] / fr**3],
                default=coef,
            )
        return np.bincount(self._slot, weights=lam * coef, minlength=len(self.hess_keys))

    def intermediate(self, alg_mod, iter_count, *args) -> bool:  # noqa: ANN001
        self.iterations = int(iter_count)
        return True


def _solve_cyipopt(model: ConvexModel, options: dict[str, Any]) -> _Solution:
    import cyipopt

    rows = _HandCodedRows(model)
    cl, cu = model.row_bounds()
    problem = cyipopt.Problem(
        n=model.num_vars, m=rows.m, problem_obj=rows, lb=model.lb, ub=model.ub, cl=cl, cu=cu
    )
    for key, value in options.items():
        problem.add_option(key, value)
    x, info = problem.solve(model.x0.copy())
    return _Solution(
        x=np.asarray(x, dtype=float),
        status=_STATUS.get(int(info["status"]), f"status {info['status']}"),
        iterations=rows.iterations,
    )


# -- the entry point --------------------------------------------------------------
def refine(
    instance: Instance,
    stage_plan: StagePlan,
    *,
    backend: str = "casadi",
    tol: float = 1e-9,
    keep_d_safe: bool = False,
    max_iter: int = DEFAULT_MAX_ITER,
    range_margin: float = RANGE_MARGIN,
    speed_eps: float = SPEED_EPS,
    verify_plan: bool = True,
) -> RefineResult:
    """Re-optimise a stage plan's positions and flight times with exact norms.

    Solves the convex problem of the module docstring: stages, serve pairs
    (hence ``tau_s``), assignment and trees stay; every position that no
    serve pair fixes, and every flight time, is chosen to minimise
    ``T = sum tau_s + sum f_s``. The optimum is global (module docstring).

    Parameters
    ----------
    instance
        The CP instance.
    stage_plan
        A stage plan with a spanning tree at every stage (MODEL.md section 6),
        e.g. ``run_method("pmtp", instance).stage_plan``. A served UAV's
        position is overwritten by its CP; other positions are the start point.
    backend
        ``"casadi"`` (Ipopt from the CasADi wheel) or ``"cyipopt"`` (the
        system's Ipopt through cyipopt). Both solve the same model with the
        same options (:func:`ipopt_options`).
    tol
        Ipopt's tolerance in the model's scaled units (``L = max range``).
    keep_d_safe
        Add the linearised separation rows of :func:`stage_separation` at the
        stage positions (a convex restriction; not during transitions).
    max_iter
        Ipopt's iteration limit.
    range_margin
        Metres by which every range is shrunk (and ``d_safe`` widened) in the
        model, so that the plan keeps them despite the solver's tolerance.
    speed_eps
        Smoothing of the speed rows (m): each flight time in the model is at
        most ``speed_eps / v_max`` above the exact one (module docstring).
    verify_plan
        Put the refined plan through :func:`seamless.verify.verify` and keep
        the report (default). The result never hides a violation: a plan that
        breaks ``d_safe`` mid-transition is returned with that report.

    Returns
    -------
    RefineResult

    Raises
    ------
    InputError
        For an unknown backend, a bad option, or a stage plan that cannot be
        refined (the message names the stage and the field).
    """
    if backend not in BACKENDS:
        raise InputError("backend", backend, f"unknown backend; known: {', '.join(BACKENDS)}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise InputError("tol", tol, "must be positive")
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise InputError("max_iter", max_iter, "must be a positive integer")
    if not (isinstance(range_margin, (int, float)) and 0 <= range_margin < min(instance.r_u2u, instance.r_u2b)):
        raise InputError("range_margin", range_margin, "must be non-negative and below the ranges")
    if not (isinstance(speed_eps, (int, float)) and speed_eps > 0):
        raise InputError("speed_eps", speed_eps, "must be positive (it keeps the speed rows smooth)")
    t0 = time.perf_counter()
    model = build_model(
        instance, stage_plan, keep_d_safe=keep_d_safe, range_margin=range_margin, speed_eps=speed_eps
    )
    version = solver_version(backend)
    solve = _solve_casadi if backend == "casadi" else _solve_cyipopt
    sol = solve(model, ipopt_options(float(tol), max_iter))
    refined = _rebuild(instance, stage_plan, model, sol.x, backend, keep_d_safe)
    wall = time.perf_counter() - t0
    start = _rebuild(instance, stage_plan, model, model.x0, backend, keep_d_safe)
    return RefineResult(
        stage_plan=refined,
        completion_time=refined.completion_time(instance),
        objective=model.objective_seconds(sol.x),
        status=sol.status,
        success=sol.status in _SUCCESS,
        iterations=sol.iterations,
        wall_s=wall,
        backend=backend,
        solver_version=version,
        input_completion_time=start.completion_time(instance),
        report=verify(instance, refined) if verify_plan else None,
    )


def _rebuild(
    instance: Instance, plan: StagePlan, model: ConvexModel, x: np.ndarray, backend: str, keep_d_safe: bool
) -> StagePlan:
    """The stage plan at ``x``: served UAVs exactly on their CPs, the rest from ``x``."""
    q = model.positions(x)
    for (s, m), p in served_positions(instance, plan).items():
        q[s, m] = p
    stages = tuple(Stage(q[s], st.serve, st.tree) for s, st in enumerate(plan.stages))
    extra = dict(plan.extra)
    extra["refine"] = {"backend": backend, "keep_d_safe": bool(keep_d_safe), "from_method": plan.method}
    return StagePlan(stages, method=f"{plan.method}+refine", assignment=plan.assignment, extra=extra)
