"""``T_low`` (eq. 28 of the paper) from proven per-UAV tour bounds, as a benchmarked method."""

from __future__ import annotations

from typing import Any, Mapping

from benchmarks.solvers.base import Outcome, Progress, Solver
from heuristics.bound import lower_bound
from seamless.instance import Instance


def run(instance: Instance, options: Mapping[str, Any], time_limit: float, progress: Progress) -> Outcome:
    lb = lower_bound(instance, time_limit=time_limit)
    progress.report(bound=lb.t_low if lb.certified else None)
    return Outcome("ok" if lb.certified else "timeout", "certified" if lb.certified else "uncertified",
                   lower_bound=lb.t_low if lb.certified else None,
                   extra={"t_low": lb.t_low, "tours_optimal": lb.tours_optimal})


def solvers() -> list[Solver]:
    return [Solver("bound", {}, run, "T_low of eq. (28): the per-UAV TSP bound, certified")]
