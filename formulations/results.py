"""What the exact formulations return: one solver run, the candidates for the upper bound, the sandwich.

:class:`SolveResult` is the certified sandwich of one instance (the stage
MILP's, the MINLP's, the time-indexed MILP's); :class:`BestPlan` verifies every
candidate plan (repairing ``d_safe`` where a stage plan breaks it
mid-transition) and keeps the best; :func:`outcome_of` turns a result into the
:class:`seamless.method.Outcome` every method returns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import pyomo.environ as pyo

from heuristics.base import PlanningError
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import Outcome
from seamless.plan import Plan, StagePlan
from seamless.verify import Report, verify

__all__ = ["OPTIMAL_GAP", "LIMIT_STOPS", "MilpRun", "Candidate", "SolveResult", "BestPlan", "count_model", "heuristic_candidates", "close_sandwich", "verdict",
           "refined", "outcome_of"]

OPTIMAL_GAP = 1e-5  # a certified gap this small (solver tolerances) is reported as "optimal"

#: Solver stops (Pyomo termination conditions, Bonmin's words) that mean "ran out of time or effort".
LIMIT_STOPS = ("maxTimeLimit", "iterationLimit", "maxIterations", "interrupted", "time_limit", "limit",
               "LIMIT_EXCEEDED", "TIME_LIMIT", "killed")


@dataclass(frozen=True)
class MilpRun:
    """One variant (or time-indexed model) solved by one MILP solver, with every round of cuts it took."""

    variant: str
    status: str
    objective: float | None  # the incumbent's model objective
    bound: float | None  # HiGHS's dual bound
    nodes: int | None
    wall_s: float
    build_s: float
    stage_plan: StagePlan | None
    proven_optimal: bool
    num_vars: int
    num_binaries: int
    num_constraints: int
    solver: str = "highs"
    solver_version: str | None = None
    solver_status: str | None = None  # the solver's own word (status is formulations.mip_solvers's vocabulary)
    root_bound: float | None = None  # the dual bound when the search left the root node (HiGHS reports it)
    overhead_s: float = 0.0  # outside the solver's run: export to the solver and loading the solution back
    trace: tuple[tuple[float, float | None, float | None], ...] = ()  # (t, incumbent, bound), the solver's
    plan_verdict: str | None = None  # the verifier on the incumbent's plan as read back: "feasible" or what breaks

    @property
    def gap(self) -> float | None:
        if self.objective is None or self.bound is None or self.objective <= 0:
            return None
        return (self.objective - self.bound) / self.objective


@dataclass(frozen=True)
class Candidate:
    """A plan offered for the upper bound, and what became of it."""

    source: str
    completion_time: float | None  # exact, after repair if any; None if not counted
    counted: bool
    note: str


@dataclass(frozen=True)
class SolveResult:
    """The certified sandwich of one instance."""

    status: str
    lower_bound: float | None
    upper_bound: float | None
    gap: float | None
    t_low: float | None
    plan: StagePlan | None
    plan_source: str | None
    runs: tuple[MilpRun, ...]
    candidates: tuple[Candidate, ...]
    wall_s: float
    options: Mapping[str, Any]
    notes: tuple[str, ...] = ()
    report: Report | None = None  # the verifier's report on ``plan``

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "lower_bound": self.lower_bound,
            "upper_bound": self.upper_bound,
            "gap": self.gap,
            "t_low": self.t_low,
            "plan_source": self.plan_source,
            "wall_s": self.wall_s,
            "options": dict(self.options),
            "runs": [
                {k: v for k, v in asdict(r).items() if k != "stage_plan"} | {"gap": r.gap} for r in self.runs
            ],
            "candidates": [asdict(c) for c in self.candidates],
            "notes": list(self.notes),
            "certificate": (
                "for the stage model with at most {S} stages ({mo} motion-only stages) and one tree per "
                "transition; lower = {lo}; upper = best verified plan".format(
                    S=self.options.get("stages"),
                    mo="with" if self.options.get("motion_only") else "without",
                    lo="max(T_low, dual bound of the lower variant)" if self.options.get("assignment") == "region"
                    else "dual bound of the lower variant",
                )
            ),
        }


# -- one MILP solve -----------------------------------------------------------------


class BestPlan:
    """The best verified plan offered so far, and every candidate's fate.

    :meth:`offer` verifies a plan; a stage plan whose only fault is ``d_safe``
    broken mid-transition is repaired by splitting transitions
    (:mod:`heuristics.repair`), and counted only if it still fits the stage model
    (``max_stages``, ``motion_only``) that the lower bound certifies; anything
    else infeasible is not counted. Each offer leaves a :class:`Candidate`
    saying what became of it.
    """

    def __init__(self, instance: Instance, candidates: list[Candidate] | None = None, *,
                 max_stages: int | None = None, motion_only: bool = True) -> None:
        self.instance = instance
        self.candidates = candidates if candidates is not None else []
        # a repaired stage plan must still be a plan of the model the lower bound certifies
        self.max_stages, self.motion_only = max_stages, motion_only
        self.plan: StagePlan | Plan | None = None
        self.report: Report | None = None
        self.T = math.inf
        self.source: str | None = None

    def offer(self, plan: StagePlan | Plan | None, source: str) -> float | None:
        """Verify ``plan`` and keep it if it is the best so far; its verified completion time, or ``None``."""
        if plan is None:
            return None
        counted = self._count(plan, source)
        if counted is None:
            return None
        p, report = counted
        if report.completion_time < self.T - 1e-9:
            self.plan, self.report, self.T, self.source = p, report, report.completion_time, source
        return report.completion_time

    def _count(self, plan, source: str):
        from heuristics.repair import repair_separation

        report = verify(self.instance, plan)
        if report.feasible:
            self.candidates.append(Candidate(source, report.completion_time, True, "verified"))
            return plan, report
        kinds = {v.kind for v in report.violations}
        if kinds == {"separation"} and isinstance(plan, StagePlan):
            try:
                fixed, n = repair_separation(self.instance, plan)
            except PlanningError as exc:
                self.candidates.append(Candidate(source, None, False,
                                                 f"breaks d_safe mid-transition; repair failed ({exc}); not counted"))
                return None
            rep = verify(self.instance, fixed)
            outside = None
            if self.max_stages is not None and len(fixed.stages) > self.max_stages:
                outside = f"{len(fixed.stages)} stages > S_max = {self.max_stages}"
            elif n and not self.motion_only:
                outside = "motion-only stages, which this model forbids"
            if rep.feasible and outside is not None:
                self.candidates.append(Candidate(source, None, False, f"d_safe repaired with {n} motion-only "
                                                 f"stages, but the repaired plan has {outside}; not counted"))
                return None
            if rep.feasible:
                self.candidates.append(Candidate(source, rep.completion_time, True,
                                                 f"d_safe repaired with {n} motion-only stages"))
                return fixed, rep
        first = report.violations[0]
        self.candidates.append(Candidate(source, None, False, f"infeasible ({', '.join(sorted(kinds))}; "
                                                              f"first: {first.detail}); not counted"))
        return None


def heuristic_candidates(instance: Instance, names, best: BestPlan, notes: list[str], *, assignment: str,
                         max_stages: int, motion_only: bool) -> dict[str, StagePlan]:
    """Plan with each heuristic in ``names``, offer every stage plan that fits the stage model to ``best``.

    A region plan is a joint plan too; a plan with more than ``max_stages``
    stages, or (without ``motion_only``) with a stage that serves nothing, does
    not fit the model and is recorded as such. Returns the plans that fit.
    """
    from heuristics.base import run_method

    out: dict[str, StagePlan] = {}
    for name in names:
        try:
            res = run_method(name, instance)
        except PlanningError as exc:
            notes.append(f"{name}: {exc}")
            continue
        T = res.times.completion_time
        sp = res.stage_plan
        if sp is None:
            best.candidates.append(Candidate(name, T, False, "not a stage plan: does not fit the model"))
            continue
        if assignment == "joint":
            sp = replace(sp, assignment="joint")
        if len(sp.stages) > max_stages:
            best.candidates.append(Candidate(name, T, False,
                                             f"{len(sp.stages)} stages > S_max = {max_stages}: does not fit the model"))
            continue
        if not motion_only and any(not st.serve for st in sp.stages):
            best.candidates.append(Candidate(name, T, False, "has motion-only stages, which this model forbids"))
            continue
        out[name] = sp
        best.offer(sp, name)
    return out


def close_sandwich(lower: float | None, upper: float | None, notes: list[str], *, infeasible: bool = False,
                   failed: bool = False, tol_abs: float = 0.0, rel_gap: float | None = None) -> tuple[float | None, str]:
    """The certified gap ``(upper - lower) / upper`` and the status of a sandwich.

    ``optimal`` when ``upper - lower <= max(OPTIMAL_GAP upper, tol_abs, rel_gap upper)``,
    ``feasible`` with a verified plan, otherwise ``infeasible`` (proven),
    ``error`` (the solver failed) or ``no_plan``. A lower bound above the upper
    one is noted as a warning.
    """
    both = lower is not None and upper is not None and math.isfinite(lower)
    gap = max(0.0, (upper - lower) / upper) if both and upper > 0 else None
    if both and lower > upper + 1e-6 * max(1.0, upper):
        notes.append(f"WARNING: lower bound {lower:.6f} exceeds upper bound {upper:.6f}")
    if both and upper - lower <= max(OPTIMAL_GAP * upper, tol_abs, (rel_gap or 0.0) * upper):
        return gap, "optimal"
    if upper is not None:
        return gap, "feasible"
    if infeasible:
        return gap, "infeasible"
    return gap, "error" if failed else "no_plan"


def verdict(instance: Instance, plan) -> str | None:
    """``"feasible"``, or the kinds of violation, of a plan read back from a model (``None``: no plan)."""
    if plan is None:
        return None
    report = verify(instance, plan)
    return "feasible" if report.feasible else "breaks " + ", ".join(sorted({v.kind for v in report.violations}))


def count_model(model: pyo.ConcreteModel) -> tuple[int, int, int]:
    """Active variables, binaries and constraints of a Pyomo model."""
    vars_ = list(model.component_data_objects(pyo.Var, active=True))
    nb = sum(1 for v in vars_ if v.is_binary())
    nc = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True))
    return len(vars_), nb, nc


def refined(instance: Instance, plan: StagePlan, notes: list[str], label: str) -> StagePlan | None:
    """``plan`` re-optimised with exact norms (:func:`formulations.refine.refine`), named ``label``; or ``None``."""
    from formulations.refine import refine

    try:
        res = refine(instance, plan)
    except InputError as exc:
        notes.append(f"{label}: not refined ({exc})")
        return None
    if not res.success:
        notes.append(f"{label}: refinement failed ({res.status})")
        return None
    return replace(res.stage_plan, method=label)


def outcome_of(method: str, instance: Instance, res: SolveResult, bound_problem: str | None) -> Outcome:
    """The :class:`~seamless.method.Outcome` of a :class:`SolveResult`.

    ``timeout`` when some solve stopped at a limit without closing the gap
    (with what it had: the incumbent and the bound); ``ok`` when every solve
    finished (the certified gap may still be positive: the two polygon
    variants need not meet); ``failed`` without a plan or a bound.
    ``bound_problem`` names the problem whose optimum the lower bound bounds.
    """
    limited = any(any(w in str(r.status) for w in LIMIT_STOPS) for r in res.runs)
    if res.status in ("optimal", "infeasible"):
        status = "ok"
    elif res.status == "feasible":
        status = "timeout" if limited else "ok"
    elif limited and res.lower_bound is not None:
        status = "timeout"
    else:
        status = "failed"
    nodes = [r.nodes for r in res.runs if r.nodes is not None]
    plan = res.plan.to_plan(instance) if isinstance(res.plan, StagePlan) else res.plan
    return Outcome(
        method, status, res.status, plan=plan, stage_plan=res.plan if isinstance(res.plan, StagePlan) else None,
        report=res.report, completion_time=res.upper_bound, lower_bound=res.lower_bound, upper_bound=res.upper_bound,
        nodes=sum(nodes) if nodes else None, wall_s=res.wall_s,
        error=None if status != "failed" else "; ".join(res.notes) or res.status,
        info=res.to_dict(), notes=tuple(res.notes), bound_problem=bound_problem if res.lower_bound is not None else None)
