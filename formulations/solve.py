"""The certified sandwich of the stage model of P2 (docs/model.md section 8): the ``stage-milp`` method.

:func:`solve_stage_milp` is what ``seamless solve --formulation stage-milp``
runs. It solves the lower variant (its dual bound, with ``T_low`` in region
mode, is the certified lower bound) and the upper variant (its plans keep the
exact ranges and speed) with :func:`formulations.milp_solve.solve_milp`,
optionally refines both structures with exact norms, and takes the best
*verified* plan among them and the heuristic plans that fit the model as the
upper bound:

    *certified, for the stage model with at most S_max stages (with or without
    motion-only stages, as stated) and one tree per transition*:
    ``lower = max(T_low, dual bound of the lower variant)`` (region; the dual
    bound alone in joint mode), ``upper`` = best verified completion time,
    ``gap = (upper - lower) / upper``.

A plan that breaks ``d_safe`` mid-transition is repaired by splitting the
transition (:mod:`heuristics.repair`); if repair fails it is not counted, and
the result says which happened to every candidate.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import replace
from typing import Any, Callable

from formulations.milp_solve import solve_milp
from formulations.options import StageMilpOptions
from formulations.results import (BestPlan, Candidate, MilpRun, SolveResult, close_sandwich, heuristic_candidates,
                                  outcome_of, refined)
from formulations.stage_milp import MilpOptions
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import Method, Outcome, Progress, register
from seamless.plan import StagePlan

__all__ = ["solve_stage_milp", "load_stage_plan", "StageMilp"]


def solve_stage_milp(instance: Instance, options: StageMilpOptions | None = None, /, *,
                     warm_start: StagePlan | None = None, progress: Callable[..., None] | None = None,
                     **overrides: Any) -> SolveResult:
    """The certified sandwich of the stage model (module docstring).

    ``options`` (or ``overrides``) are :class:`formulations.options.StageMilpOptions`;
    ``time_limit`` applies to each MILP solve. ``warm_start`` (default: the
    stage plan in ``options.warm_start``, else PMTP's plan) seeds the lower
    variant, whose polygons admit every plan with exact ranges;
    ``use_warm_start=False`` gives HiGHS no start. ``use_tour_bounds=False``
    keeps ``T_low`` and the tour bounds out of the model (they still enter the
    certified lower bound in region mode). ``backhaul=False`` drops the range
    rows and flows (a relaxation: its dual bound is still a valid lower bound;
    its plans are not, and fail verification if offered). The plain big-M
    model of the formulation-strength benchmark is ``flow="single",
    cuts=False, symmetry=False, oa_rounds=0, big_m="naive",
    use_warm_start=False``. ``progress(incumbent=..., bound=..., note=...)``, if
    given, hears the best verified plan and the certified lower bound as each
    becomes known (``T_low``, each heuristic, each variant), so a caller that is
    stopped still has them.
    """
    from heuristics.bound import lower_bound as t_low_bound

    o = StageMilpOptions.build(options, **overrides)
    if warm_start is None and o.warm_start is not None:
        warm_start = load_stage_plan(o.warm_start, instance)
    t0 = time.perf_counter()
    S = o.stages if o.stages is not None else max(instance.num_cps, 1)
    notes: list[str] = []
    candidates: list[Candidate] = []
    best = BestPlan(instance, candidates, max_stages=S, motion_only=o.motion_only)

    def tell(note: str, bound: float | None = None) -> None:
        if progress is not None:
            progress(incumbent=best.T if best.plan is not None else None, bound=bound, note=note)

    t_low = None
    tour_bounds = None
    if o.assignment == "region":
        lb = t_low_bound(instance)
        t_low, tour_bounds = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
        tell("T_low", t_low if lb.certified else None)
    heur_plans = heuristic_candidates(instance, o.heuristics, best, notes, assignment=o.assignment,
                                      max_stages=S, motion_only=o.motion_only)
    if heur_plans:
        tell(", ".join(heur_plans))
    base = MilpOptions.of(o, stages=S, t_low=t_low if o.use_tour_bounds else None,
                          tour_bounds=tour_bounds if o.use_tour_bounds else None)
    runs: list[MilpRun] = []
    start = (warm_start if warm_start is not None else heur_plans.get("pmtp")) if o.use_warm_start else None
    for variant in o.variants:
        tell(f"{variant} variant: solving")
        run, n = solve_milp(instance, replace(base, variant=variant), time_limit=o.time_limit, gap=o.gap,
                            threads=o.threads, warm_start=start if variant == "lower" else None,
                            oa_rounds=o.oa_rounds if variant == "lower" else 0, highs_options=o.highs_options,
                            solver=o.solver, progress=progress)
        notes.extend(f"{variant}: {x}" for x in n)
        runs.append(run)
        if run.stage_plan is not None:
            if variant == "upper":
                best.offer(run.stage_plan, "upper")
            if o.refine:
                best.offer(refined(instance, run.stage_plan, notes, f"{variant}+refine"), f"{variant}+refine")
        tell(f"{variant} variant: {run.status}", run.bound if variant == "lower" else None)  # the lower dual bound is valid
    if o.refine:
        for name, sp in heur_plans.items():
            best.offer(refined(instance, sp, notes, f"{name}+refine"), f"{name}+refine")
    lower_run = next((r for r in runs if r.variant == "lower"), None)
    lower = None
    if lower_run is not None and lower_run.bound is not None:
        lower = lower_run.bound
    if t_low is not None:
        lower = t_low if lower is None else max(lower, t_low)
    upper = best.T if best.plan is not None else None
    gap_v, status = close_sandwich(lower, upper, notes,
                                   infeasible=lower_run is not None and lower_run.status == "infeasible")
    opts = {"formulation": "stage-milp", **o.to_dict(), "stages": S,
            "warm_start": start.method if start is not None else None}
    return SolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best.plan,
        plan_source=best.source, runs=tuple(runs), candidates=tuple(candidates),
        wall_s=time.perf_counter() - t0, options=opts, notes=tuple(notes), report=best.report,
    )


def load_stage_plan(path: str, instance: Instance) -> StagePlan:
    """The stage plan in ``path`` (a warm start); any other plan is an :class:`InputError`."""
    from seamless.plan import load_plan

    plan = load_plan(path, instance)
    if not isinstance(plan, StagePlan):
        raise InputError("--warm-start", str(path), "expected a stage plan file (with 'stages')")
    return plan


@register
class StageMilp(Method):
    """The stage MILP's certified sandwich as a method."""

    name = "stage-milp"
    summary = "the stage MILP of P2 on HiGHS: certified lower (J-gon relaxation, T_low) and upper bounds"
    command = "solve"
    options_type = StageMilpOptions
    makes_stage_plan = True

    def task_options(self, options: StageMilpOptions, time_limit: float) -> StageMilpOptions:
        """Each variant's solve gets ``time_limit_share`` of the task's limit (at least 1 s)."""
        o = super().task_options(options, time_limit)
        return dataclasses.replace(o, time_limit=max(o.time_limit_share * time_limit, 1.0))

    def solve(self, instance: Instance, options: StageMilpOptions, progress: Progress) -> Outcome:
        res = solve_stage_milp(instance, options, progress=progress)
        progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="stage-milp: done")
        return outcome_of(self.name, instance, res, f"p2-{options.assignment}")
