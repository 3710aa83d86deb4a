r"""Convex refinement of a stage plan's continuous part (docs/model.md sections 6 and 8).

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
    & && \text{(eqs. 11-13, 19-20 with Proposition 1; docs/model.md section 6)}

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
(docs/model.md section 6); no option here models that. Every refined plan is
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

import time
from dataclasses import dataclass

import numpy as np

from formulations.refine_backends import BACKENDS, SUCCESS, ipopt_options, solve_casadi, solve_cyipopt, solver_version
from formulations.refine_model import RANGE_MARGIN, SPEED_EPS, ConvexModel, build_model, served_positions
from heuristics.base import PlannerMethod, PlanningError
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import Options, Progress, option, register
from seamless.plan import Stage, StagePlan
from seamless.verify import Report, verify

__all__ = ["BACKENDS", "RANGE_MARGIN", "SPEED_EPS", "RefineResult", "RefineOptions", "Refine", "refine"]

DEFAULT_MAX_ITER = 3000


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
        A stage plan with a spanning tree at every stage (docs/model.md section 6),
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
    solve = solve_casadi if backend == "casadi" else solve_cyipopt
    sol = solve(model, ipopt_options(float(tol), max_iter))
    refined = _rebuild(instance, stage_plan, model, sol.x, backend, keep_d_safe)
    wall = time.perf_counter() - t0
    start = _rebuild(instance, stage_plan, model, model.x0, backend, keep_d_safe)
    return RefineResult(
        stage_plan=refined,
        completion_time=refined.completion_time(instance),
        objective=model.objective_seconds(sol.x),
        status=sol.status,
        success=sol.status in SUCCESS,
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


@dataclass(frozen=True)
class RefineOptions(Options):
    """Options of the ``refine`` method: which heuristic's structure, which Ipopt."""

    source: str = option("pmtp", "the planner whose stage plan is refined", choices=("pmtp", "cstp"))
    backend: str = option("casadi", "Ipopt from the CasADi wheel, or the system's Ipopt through cyipopt",
                          choices=BACKENDS)
    tol: float = option(1e-9, "Ipopt's tolerance in the model's scaled units", above=0)
    max_iter: int = option(DEFAULT_MAX_ITER, "Ipopt's iteration limit", low=1)
    keep_d_safe: bool = option(False, "keep d_safe at the stage positions (linearised rows)")


@register
class Refine(PlannerMethod):
    """A heuristic's stage plan re-optimised with exact norms, as a method."""

    name = "refine"
    summary = "a heuristic's stage plan re-optimised with exact norms on Ipopt (CasADi or cyipopt)"
    options_type = RefineOptions
    makes_stage_plan = True

    def plan(self, instance: Instance, options: RefineOptions, progress: Progress):
        from heuristics.base import run_method

        base = run_method(options.source, instance)
        progress.report(incumbent=base.times.completion_time, note=options.source)
        res = refine(instance, base.stage_plan, backend=options.backend, tol=options.tol, max_iter=options.max_iter,
                     keep_d_safe=options.keep_d_safe, verify_plan=False)
        info = {"objective": res.objective, "iterations": res.iterations, "solver_version": res.solver_version,
                "input_completion_time": base.times.completion_time, "refine_wall_s": res.wall_s,
                "status": res.status}
        if not res.success:
            raise PlanningError(f"refine: Ipopt ended with {res.status}")
        return res.stage_plan, info
