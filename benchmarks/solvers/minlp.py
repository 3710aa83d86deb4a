"""The convex MINLP of P2 on Bonmin (``formulations.minlp.solve_minlp``) as a benchmarked method.

It gets 90 % of the task's time limit (Bonmin runs in its own child process,
killed by ``solve_minlp`` itself if it overruns).
"""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver, options_of
from benchmarks.solvers.stage_milp import outcome_of
from formulations.minlp import solve_minlp
from seamless.instance import Instance

EXCLUDE = ("time_limit", "warm_start", "solver_options", "isolate")


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    res = solve_minlp(instance, time_limit=0.9 * time_limit, **options)
    progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="minlp")
    return outcome_of(res)


def solvers() -> list[Solver]:
    return [Solver("minlp", options_of(solve_minlp, EXCLUDE), run,
                   "convex MINLP of P2 with exact norms, CasADi + Bonmin B-BB",
                   {"assignment": ("region", "joint")})]
