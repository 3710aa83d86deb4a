"""The time-indexed MILP of P1 (``formulations.time_milp.solve_time_milp``) as a benchmarked method.

``dt`` (s) is the grid step (default 10 s). The plan it returns is feasible
for P1, so its completion time bounds P1's optimum from above; it is not a
plan of P2's stage model, and it gives no lower bound on P1 (``lower_bound``
stays empty). The task's time limit bounds HiGHS's time over all of its
rounds (``solve_time_milp``'s own rule).
"""

from __future__ import annotations

import inspect
from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver, options_of
from benchmarks.solvers.stage_milp import outcome_of
from formulations.time_milp import solve_time_milp
from seamless.instance import Instance

EXCLUDE = ("time_limit", "warm_start", "warm_grid")
DEFAULT_DT = 10.0


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    opts = dict(options)
    opts.setdefault("threads", 1)
    res = solve_time_milp(instance, time_limit=time_limit, **opts)
    progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="time-milp")
    return outcome_of(res, {"dt": opts["dt"]})


def solvers() -> list[Solver]:
    defaults = {k: (DEFAULT_DT if v is inspect.Parameter.empty else v)
                for k, v in options_of(solve_time_milp, EXCLUDE).items()}
    return [Solver("time-milp", defaults, run, "time-indexed MILP of P1 on a grid of dt seconds (HiGHS)",
                   {"assignment": ("region", "joint")})]
