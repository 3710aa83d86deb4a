"""The paper's planners, PMTP (Algorithm 2), TTP and CSTP, as benchmarked methods.

Options are the planners' own keyword arguments (``heuristics.pmtp``,
``heuristics.ttp``, ``heuristics.cstp``). The plan is verified by
``heuristics.base.run_method``; a plan that fails the verifier is a failed
task, never a result. The time limit is enforced by the runner only (the
planners have none).
"""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver, options_of
from heuristics.base import METHODS, PlanningError, _load_all, run_method
from seamless.instance import Instance


def _runner(name: str):
    def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
        try:
            res = run_method(name, instance, **options)
        except PlanningError as exc:
            return Outcome("failed", "planning_error", error=str(exc))
        t = res.times.completion_time
        progress.report(incumbent=t)
        return Outcome("ok", "verified", completion_time=t, upper_bound=t,
                       extra={"wall_s_planning": res.wall_s, "info": res.info})

    return run


def solvers() -> list[Solver]:
    _load_all()
    text = {"pmtp": "PMTP, the paper's point-matching planner (Algorithm 2)",
            "ttp": "TTP, the paper's traversal baseline", "cstp": "CSTP, the paper's cluster-sequence baseline"}
    return [Solver(n, options_of(METHODS[n]), _runner(n), text[n]) for n in ("pmtp", "ttp", "cstp")]
