"""Convex refinement of a heuristic's stage plan (``formulations.refine``) on either Ipopt.

``backend = "casadi"`` is the CasADi wheel's Ipopt, ``"cyipopt"`` Debian's
Ipopt through cyipopt. The two solve the same problem; comparing their rows
measures how far they agree. ``source`` names the heuristic whose structure is
kept (``pmtp`` or ``cstp``, the planners that make stage plans).
"""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver
from formulations.refine import refine
from heuristics.base import PlanningError, run_method
from seamless.instance import Instance


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    opts = {"backend": "casadi", "source": "pmtp", "tol": 1e-9} | dict(options)
    try:
        base = run_method(opts["source"], instance)
    except PlanningError as exc:
        return Outcome("failed", "planning_error", error=str(exc))
    progress.report(incumbent=base.times.completion_time, note=opts["source"])
    res = refine(instance, base.stage_plan, backend=opts["backend"], tol=opts["tol"])
    extra = {"objective": res.objective, "iterations": res.iterations, "solver_version": res.solver_version,
             "input_completion_time": base.times.completion_time, "refine_wall_s": res.wall_s}
    if not res.success or not res.report.feasible:
        why = res.status if not res.success else "refined plan fails the verifier"
        return Outcome("failed", res.status, error=why, extra=extra)
    progress.report(incumbent=res.completion_time)
    return Outcome("ok", res.status, completion_time=res.completion_time, upper_bound=res.completion_time,
                   extra=extra)


def solvers() -> list[Solver]:
    return [Solver("refine", {"backend": "casadi", "source": "pmtp", "tol": 1e-9}, run,
                   "a heuristic's stage plan re-optimised with exact norms on Ipopt (CasADi or cyipopt)",
                   {"backend": ("casadi", "cyipopt"), "source": ("pmtp", "cstp")})]
