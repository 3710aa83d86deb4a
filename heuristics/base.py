"""One small interface for every planner (benchopt-style: one file per method).

A planner is a function ``plan(instance, **options) -> Plan | StagePlan``.
:func:`run_method` calls it, converts a stage plan to its timed plan, and
puts the result through the one verifier: a method never returns an
infeasible plan as a result, it raises :class:`PlanningError` with the reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from seamless.errors import InputError
from seamless.plugins import import_present
from seamless.instance import Instance
from seamless.plan import Plan, PlanTimes, StagePlan, plan_times
from seamless.verify import Report, verify

__all__ = ["PlanningError", "MethodResult", "register_method", "METHODS", "run_method", "chain_tree"]


class PlanningError(RuntimeError):
    """A method could not produce a feasible plan; the message says why."""


@dataclass(frozen=True)
class MethodResult:
    """A verified plan of one method.

    Attributes
    ----------
    method
        The method's name.
    plan
        The timed plan (MODEL.md section 5), accepted by the verifier.
    stage_plan
        The stage plan with its trees (MODEL.md section 6), for methods that
        make one (PMTP, CSTP); ``None`` otherwise.
    report
        The verifier's report on ``plan``.
    times
        Completion, collecting and other time.
    wall_s
        Seconds spent planning (verification excluded).
    info
        Method-specific facts (choices taken, counts), JSON-serialisable.
    """

    method: str
    plan: Plan
    stage_plan: StagePlan | None
    report: Report
    times: PlanTimes
    wall_s: float
    info: dict[str, Any] = field(default_factory=dict)


Planner = Callable[..., "tuple[Plan | StagePlan, dict[str, Any]]"]
METHODS: dict[str, Planner] = {}


def register_method(name: str) -> Callable[[Planner], Planner]:
    """Decorator: make a planner available to :func:`run_method` as ``name``.

    The planner returns ``(plan_or_stage_plan, info)``.
    """

    def deco(fn: Planner) -> Planner:
        METHODS[name] = fn
        return fn

    return deco


def chain_tree(num_uavs: int) -> tuple[tuple[int, int], ...]:
    """The relay chain BS - UAV 0 - UAV 1 - ... as tree edges (node ``m + 1`` is UAV ``m``)."""
    return tuple((m, m + 1) for m in range(num_uavs))


def run_method(name: str, instance: Instance, **options: Any) -> MethodResult:
    """Plan with method ``name`` and verify the plan.

    Raises
    ------
    InputError
        For an unknown method.
    PlanningError
        If the method fails or its plan does not pass the verifier.
    """
    _load_all()
    if name not in METHODS:
        raise InputError("method", name, f"unknown method; known: {', '.join(sorted(METHODS))}")
    t0 = time.perf_counter()
    out, info = METHODS[name](instance, **options)
    wall = time.perf_counter() - t0
    stage_plan = out if isinstance(out, StagePlan) else None
    plan = out.to_plan(instance) if stage_plan is not None else out
    report = verify(instance, plan)
    if not report.feasible:
        first = report.violations[0]
        raise PlanningError(
            f"{name} produced an infeasible plan on {instance.name}: {len(report.violations)} violations, "
            f"first {first.kind} at t={first.t:.3f} s ({first.detail})"
        )
    return MethodResult(name, plan, stage_plan, report, plan_times(plan), wall, dict(info))


def _load_all() -> None:
    import_present(("heuristics.pmtp", "heuristics.ttp", "heuristics.cstp", "heuristics.p1"))
