"""What every planner shares: the verified result, the error, the relay chain.

A planner is a :class:`PlannerMethod` (``seamless.method``): its ``plan``
returns a plan or a stage plan and what it did; :meth:`PlannerMethod.solve`
converts a stage plan to its timed plan and puts it through the one
verifier. A method never returns an infeasible plan as a result: it ends
``failed`` with the reason (:class:`PlanningError`). :func:`run_method` is the
short way to call a planner by name and get the verified plan or the error.
"""

from __future__ import annotations

import time
from typing import Any

from seamless.instance import Instance
from seamless.method import Method, Options, Outcome, Progress, get_method
from seamless.plan import Plan, StagePlan
from seamless.verify import verify

__all__ = ["PlanningError", "PlannerMethod", "run_method", "chain_tree"]


class PlanningError(RuntimeError):
    """A method could not produce a feasible plan; the message says why."""


def chain_tree(num_uavs: int) -> tuple[tuple[int, int], ...]:
    """The relay chain BS - UAV 0 - UAV 1 - ... as tree edges (node ``m + 1`` is UAV ``m``)."""
    return tuple((m, m + 1) for m in range(num_uavs))


class PlannerMethod(Method):
    """A method that makes one plan: ``plan(instance, options, progress) -> (plan or stage plan, info)``."""

    command = "plan"

    def plan(self, instance: Instance, options: Options, progress: Progress) -> tuple[Plan | StagePlan, dict[str, Any]]:
        raise NotImplementedError

    def solve(self, instance: Instance, options: Options, progress: Progress) -> Outcome:
        t0 = time.perf_counter()
        try:
            out, info = self.plan(instance, options, progress)
        except PlanningError as exc:
            return Outcome(self.name, "failed", "planning_error", error=str(exc), wall_s=time.perf_counter() - t0)
        wall = time.perf_counter() - t0
        stage_plan = out if isinstance(out, StagePlan) else None
        plan = out.to_plan(instance) if stage_plan is not None else out
        report = verify(instance, plan)
        if not report.feasible:
            first = report.violations[0]
            return Outcome(self.name, "failed", "infeasible", wall_s=wall, info=dict(info), error=(
                f"{self.name} produced an infeasible plan on {instance.name}: {len(report.violations)} violations, "
                f"first {first.kind} at t={first.t:.3f} s ({first.detail})"))
        T = report.completion_time
        progress.report(incumbent=T, note=f"{self.name}: verified plan")
        return Outcome(self.name, "ok", "verified", plan=plan, stage_plan=stage_plan, report=report,
                       completion_time=T, upper_bound=T, wall_s=wall, info=dict(info))


def run_method(name: str, instance: Instance, options: Options | None = None, /, **overrides: Any) -> Outcome:
    """Plan with the planner ``name`` and return its verified outcome.

    Raises
    ------
    InputError
        For an unknown method or a bad option.
    PlanningError
        If the method fails or its plan does not pass the verifier.
    """
    method = get_method(name, "plan")
    out = method.run(instance, options, **overrides)
    if out.plan is None:
        raise PlanningError(out.error or f"{name} returned no plan")
    return out
