"""The stage MILP of P2 (``formulations.solve.solve_stage_milp``) as a benchmarked method.

The task's time limit ``T`` is shared by the two variants: each HiGHS solve
gets ``T / 2`` (``time_limit_share`` changes the share). The solve reports
``T_low``, each heuristic's plan and each variant's result as it goes
(``progress``), so that even a task the runner kills has a bound and an incumbent.
"""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver, options_of
from formulations.solve import solve_stage_milp
from seamless.instance import Instance

EXCLUDE = ("time_limit", "warm_start", "heuristics", "variants", "progress")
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


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    opts = dict(options)
    share = float(opts.pop("time_limit_share", 0.5))
    opts.setdefault("threads", 1)
    res = solve_stage_milp(instance, time_limit=max(share * time_limit, 1.0), progress=progress.report, **opts)
    progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="stage-milp")
    return outcome_of(res)


def solvers() -> list[Solver]:
    defaults = options_of(solve_stage_milp, EXCLUDE) | {"time_limit_share": 0.5}
    return [Solver("stage-milp", defaults, run,
                   "stage MILP of P2 on HiGHS: certified lower (J-gon relaxation, T_low) and upper bounds",
                   CHOICES)]
