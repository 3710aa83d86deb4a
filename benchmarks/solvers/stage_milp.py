"""The stage MILP of P2 (``formulations.solve.solve_stage_milp``) as a benchmarked method.

The task's time limit ``T`` is shared by the two variants: each HiGHS solve
gets ``T / 2`` (``time_limit_share`` changes the share). Before the solve the
task reports ``T_low`` and PMTP's completion time as its bound and incumbent,
so that even a task the runner kills has both.
"""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver, options_of
from formulations.solve import solve_stage_milp
from seamless.instance import Instance

EXCLUDE = ("time_limit", "warm_start", "heuristics", "variants")
CHOICES = {"assignment": ("region", "joint"), "flow": ("single", "multi")}


#: Solver stops (Pyomo termination conditions, Bonmin's words) that mean "ran out of time or effort".
LIMIT_STOPS = ("maxTimeLimit", "iterationLimit", "maxIterations", "interrupted", "time_limit", "LIMIT_EXCEEDED",
               "TIME_LIMIT", "killed")


def outcome_of(res, extra: Mapping[str, Any] | None = None) -> Outcome:
    """An Outcome from a ``formulations.solve.SolveResult``.

    ``timeout`` when some solve stopped at a limit without closing the gap;
    ``ok`` when every solve finished (the certified gap may still be positive:
    the two polygon variants need not meet); ``failed`` without a plan or bound.
    """
    limited = any(any(w in str(r.status) for w in LIMIT_STOPS) for r in res.runs)
    if res.status in ("optimal", "infeasible"):
        status = "ok"
    elif res.status == "feasible":
        status = "timeout" if limited else "ok"
    else:
        status = "failed"
    nodes = [r.nodes for r in res.runs if r.nodes is not None]
    info = res.to_dict()
    return Outcome(
        status, res.status, completion_time=res.upper_bound, lower_bound=res.lower_bound,
        upper_bound=res.upper_bound, gap=res.gap, nodes=sum(nodes) if nodes else None,
        error=None if status != "failed" else "; ".join(res.notes) or res.status,
        extra={"plan_source": res.plan_source, "runs": info["runs"], "candidates": info["candidates"],
               "t_low": res.t_low, **(extra or {})},
    )


def _prime(instance: Instance, assignment: str, progress: Progress, time_limit: float) -> None:
    """Report T_low (region mode) and PMTP's time before the MILP starts."""
    from heuristics.base import PlanningError, run_method
    from heuristics.bound import lower_bound

    if assignment == "region":
        lb = lower_bound(instance, time_limit=time_limit)
        if lb.certified:
            progress.report(bound=lb.t_low, note="T_low")
    try:
        progress.report(incumbent=run_method("pmtp", instance).times.completion_time, note="pmtp")
    except PlanningError:
        pass


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    opts = dict(options)
    share = float(opts.pop("time_limit_share", 0.5))
    opts.setdefault("threads", 1)
    _prime(instance, opts.get("assignment", "region"), progress, time_limit)
    res = solve_stage_milp(instance, time_limit=max(share * time_limit, 1.0), **opts)
    progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="stage-milp")
    return outcome_of(res)


def solvers() -> list[Solver]:
    defaults = options_of(solve_stage_milp, EXCLUDE) | {"time_limit_share": 0.5}
    return [Solver("stage-milp", defaults, run,
                   "stage MILP of P2 on HiGHS: certified lower (J-gon relaxation, T_low) and upper bounds",
                   CHOICES)]
