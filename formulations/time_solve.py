r"""Solving the time-indexed MILP of P1 (docs/model.md sections 5, 8): the ``time-milp`` method.

**Horizon.** ``N`` is the length in steps of a grid-feasible plan built from a
stage plan (:func:`grid_from_stage_plan`: every hover rounded up to whole steps,
every transition split into equal steps inside the speed rows (:math:`c V_{max} \Delta (1 - 10^{-4})`),
accepted only if its ranges satisfy the inscribed polygons at every stage).
That plan is feasible for the model with ``N`` steps, so the grid optimum needs
at most ``N`` steps and the horizon loses nothing; the same plan, completed by
an LP with its binaries fixed (:func:`_complete_start`), is HiGHS's first
incumbent. The stage plans tried are PMTP on a copy of the instance whose
ranges are shrunk to :math:`c\,r - 0.01` m (so that its stages keep the
inscribed ranges), then PMTP and CSTP as they are, then a warm start given by
the caller; the shortest grid plan is kept.

Every plan goes through the verifier (:mod:`seamless.verify`); a plan that
breaks :math:`d_{safe}` along a step is repaired by re-solving with the
separation rows of :func:`separation_along_steps` on the offending pairs and
steps (``sep_rounds`` times at most), or reported as not counted.

The model and its constraint families are in :mod:`formulations.time_milp`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from formulations.mip_solvers import solve_model
from formulations.results import (BestPlan, Candidate, MilpRun, SolveResult, close_sandwich, count_model, outcome_of,
                                  verdict)
from formulations.time_grid import GridPlan, grid_from_stage_plan, hover_steps, retime, separation_breaks, subdivide
from formulations.time_milp import (MAX_STEPS, TimeMilpOptions, build_time_milp, complete_start, grid_from_model,
                                    separation_along_steps, set_start)
from formulations.time_refine import refine_exact
from heuristics.base import PlanningError
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import Method, Outcome, Progress, register
from seamless.plan import Plan, StagePlan

__all__ = ["TimeSolveResult", "solve_time_milp", "TimeMilp", "SHRINK_MARGIN"]

SHRINK_MARGIN = 0.1  # m below c r for the PMTP run that seeds the horizon

# -- the solve -------------------------------------------------------------------------------
@dataclass(frozen=True)
class TimeSolveResult(SolveResult):
    """:class:`formulations.solve.SolveResult` of the time-indexed model, with its grid facts.

    ``plan`` is a timed :class:`seamless.plan.Plan` (not a stage plan).
    ``grid_completion_time`` is the MILP's best plan on the grid (``L dt``),
    ``refined_completion_time`` the better of that plan re-timed (:func:`retime`)
    and re-optimised (:func:`refine_exact`) with exact norms (both
    ``None`` if the MILP gave no plan, or its plan was not counted);
    ``milp_plan`` is that plan (re-timed where counted), whichever plan is best.
    """

    dt: float | None = None
    horizon: int | None = None
    grid_completion_time: float | None = None
    refined_completion_time: float | None = None
    horizon_source: str | None = None
    milp_plan: Plan | None = None  # the MILP's own plan, re-timed where that was counted
    grid: GridPlan | None = None  # the MILP's grid plan (a warm start for a finer grid)

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out.update(dt=self.dt, horizon=self.horizon, horizon_source=self.horizon_source,
                   grid_completion_time=self.grid_completion_time,
                   refined_completion_time=self.refined_completion_time)
        out["certificate"] = (
            "upper = best verified P1 plan (the time-indexed MILP's plans keep every range, the speed and, where "
            "modelled, d_safe with exact norms in continuous time); the grid MILP's dual bound bounds only the grid "
            "model; lower = "
            + ("T_low of eq. (28), valid for P1 in region mode" if self.options.get("assignment") == "region"
               else "none known for P1 in joint mode")
        )
        return out


def _seed_grids(instance: Instance, opts: TimeMilpOptions, warm_start: StagePlan | None,
                notes: list[str], warm_grid: GridPlan | None = None) -> list[GridPlan]:
    """Grid-feasible plans from stage plans (module docstring, *Horizon*), shortest first."""
    from heuristics.base import run_method

    c = opts.shrink
    found: list[GridPlan] = []
    tries: list[tuple[str, Any]] = []
    try:
        shrunk = replace(instance, r_u2u=c * instance.r_u2u - SHRINK_MARGIN, r_u2b=c * instance.r_u2b - SHRINK_MARGIN)
        tries.append(("pmtp@c*r", lambda: run_method("pmtp", shrunk).stage_plan))
    except InputError as exc:
        notes.append(f"horizon: ranges shrunk to c r leave a CP out of reach ({exc}); PMTP at c r not tried")
    tries.append(("pmtp", lambda: run_method("pmtp", instance).stage_plan))
    tries.append(("cstp", lambda: run_method("cstp", instance).stage_plan))
    if warm_start is not None:
        tries.append((warm_start.method, lambda: warm_start))
    for name, make in tries:
        try:
            sp = make()
        except (PlanningError, InputError) as exc:
            notes.append(f"horizon: {name} failed ({exc})")
            continue
        if sp is None:
            continue
        g = grid_from_stage_plan(instance, replace(sp, method=name), opts.dt, opts.polygon, max_steps=MAX_STEPS)
        if g is None:
            notes.append(f"horizon: {name}'s stage plan breaks the inscribed range polygons or needs more than "
                         f"{MAX_STEPS} steps; not a grid plan")
            continue
        if not separation_breaks(instance, g):
            found.append(g)
        else:
            notes.append(f"horizon: {name}'s grid plan breaks d_safe or is too long; not used")
    if warm_grid is not None:
        g = subdivide(warm_grid, opts.dt)
        if g is None:
            notes.append(f"horizon: the warm grid's step {warm_grid.dt} s is not a multiple of dt; not used")
        elif separation_breaks(instance, g):
            notes.append("horizon: the warm grid breaks d_safe; not used")
        else:
            found.append(g)
    found.sort(key=lambda g: (g.num_steps, 0 if "/" in g.source else 1))  # on ties, the coarser MILP's plan
    return found


def solve_time_milp(instance: Instance, options: TimeMilpOptions | None = None, /, *,
                    warm_start: StagePlan | None = None, warm_grid: GridPlan | None = None,
                    progress: Callable[..., None] | None = None, **overrides: Any) -> TimeSolveResult:
    """Solve the time-indexed MILP of P1 and return the verified result (module docstring).

    ``options`` (or ``overrides``) are :class:`formulations.time_milp.TimeMilpOptions`.
    ``time_limit`` bounds the HiGHS time of the first solve and the separation
    rounds together, except that the first separation round always runs, with
    at least a quarter of it (so at most 1.25 ``time_limit`` in all); a solve
    stopped by it returns its incumbent and dual bound (``runs``).
    ``warm_start`` is an extra stage plan tried for the horizon and the first
    incumbent; ``warm_grid`` a grid plan of a coarser grid whose step is a
    multiple of ``dt`` (:func:`subdivide`), for the same. Candidates offered for ``upper_bound``: the MILP's grid plan,
    its re-timed plan (``refine``), and the best seed grid plan and its
    re-timing (so the upper bound is never worse than the seed's PMTP plan
    where that fits the grid). Every one goes through the verifier.
    """
    from heuristics.bound import lower_bound as t_low_bound

    opts = TimeMilpOptions.build(options, **overrides)
    if warm_start is None and opts.warm_start is not None:
        from formulations.solve import load_stage_plan

        warm_start = load_stage_plan(opts.warm_start, instance)
    assignment, time_limit, gap, threads, horizon = opts.assignment, opts.time_limit, opts.gap, opts.threads, opts.horizon
    need = int(np.max(hover_steps(instance, opts.dt)))  # every plan collects its longest CP for this many steps
    if need > MAX_STEPS or (horizon is not None and horizon > MAX_STEPS):
        raise InputError("dt", opts.dt, f"at least {max(need, horizon or 0)} steps > {MAX_STEPS}: the step is too "
                                        "short for this instance")
    t0 = time.perf_counter()
    notes: list[str] = []
    t_low = None
    if assignment == "region":
        lb = t_low_bound(instance)
        t_low = lb.t_low
        opts = replace(opts, tour_bounds=tuple(u.tour_lower_bound for u in lb.per_uav))
        if progress is not None:
            progress(bound=t_low, note="T_low")
    if t_low is not None and t_low / opts.dt > MAX_STEPS:
        raise InputError("dt", opts.dt, f"T_low / dt = {t_low / opts.dt:.0f} steps > {MAX_STEPS}: the step is too "
                                        "short for this instance")
    seeds = _seed_grids(instance, opts, warm_start, notes, warm_grid)
    if horizon is not None:
        N, hsrc = horizon, "given"
    elif seeds:
        N, hsrc = seeds[0].num_steps, seeds[0].source
    else:
        notes.append("no grid-feasible plan to set the horizon (the seed plans break the inscribed ranges); "
                     "raise the polygon's J, give a horizon or a warm start")
        return TimeSolveResult(
            status="no_plan", lower_bound=t_low, upper_bound=None, gap=None, t_low=t_low, plan=None,
            plan_source=None, runs=(), candidates=(), wall_s=time.perf_counter() - t0,
            options={"formulation": "time-milp", **opts.to_dict(), "tour_bounds": None},
            notes=tuple(notes), dt=opts.dt,
        )
    notes.append(f"horizon N = {N} steps of {opts.dt} s ({N * opts.dt:.1f} s) from {hsrc}")
    candidates: list[Candidate] = []
    best = BestPlan(instance, candidates)

    def offer(plan: Plan, source: str) -> float | None:
        T = best.offer(plan, source)
        if T is not None and progress is not None:
            progress(incumbent=best.T, note=source)
        return T

    t1 = time.perf_counter()
    tm = build_time_milp(instance, opts, N)
    accepted: GridPlan | None = None  # the shortest seed the model accepts (after the LP completion)
    for g in seeds:
        if g.num_steps > N:
            if horizon is not None:
                continue
            N = g.num_steps  # the shorter seeds were refused: the horizon of the next one
            notes.append(f"horizon raised to N = {N} steps ({g.source})")
            tm = build_time_milp(instance, opts, N)
        if set_start(tm, g) and complete_start(tm):
            accepted = g
            notes.append(f"warm-started from {g.source} ({g.num_steps} steps)")
            break
        notes.append(f"{g.source} does not fit this model as a start; not used")
    build_s = time.perf_counter() - t1
    notes.extend(tm.notes)
    runs: list[MilpRun] = []
    grid_T = refined_T = None
    grid: GridPlan | None = None
    spent = 0.0
    for rnd in range(opts.sep_rounds + 1):
        nv, nb, nc = count_model(tm.model)
        # round 0: the values are already the completed start
        pushed = accepted is not None and (rnd == 0 or (set_start(tm, accepted) and complete_start(tm)))
        # the time limit bounds all rounds together, but a separation round always gets a quarter of it
        left = None if time_limit is None else max(time_limit - spent, 0.25 * time_limit if rnd else 0.01)
        ts = time.perf_counter()
        res = solve_model(tm.model, opts.solver, time_limit=left, gap=gap, threads=threads, mip_start=pushed)
        wall = time.perf_counter() - ts
        grid = None
        if res.objective is not None:
            grid = grid_from_model(tm)
        elif pushed and rnd == 0 and res.status != "infeasible":
            # the solver stopped (time limit) before it took the start in; the start is a feasible point of the
            # model all the same (LP-completed), so it stands as the grid model's incumbent
            grid = replace(accepted, source="time-milp(start)")
            notes.append(f"{opts.solver} returned no incumbent ({res.status}) although given a feasible start; "
                         f"the start ({accepted.source}) stands as the grid model's incumbent")
        notes.extend(f"{opts.solver}: {n}" for n in res.notes)
        runs.append(MilpRun(
            variant="time-indexed" if rnd == 0 else f"time-indexed+sep{rnd}", status=res.status,
            objective=res.objective, bound=res.bound, nodes=res.nodes, wall_s=wall,
            build_s=build_s if rnd == 0 else 0.0, stage_plan=None, proven_optimal=res.proven_optimal,
            num_vars=nv, num_binaries=nb, num_constraints=nc, solver=opts.solver, solver_version=res.version,
            solver_status=res.solver_status, root_bound=res.root_bound, overhead_s=res.export_s + res.load_s,
            trace=tuple((spent + p.t, p.incumbent, p.bound) for p in res.trace),
        ))
        spent += wall
        if grid is None:
            break
        breaks = separation_breaks(instance, grid)
        if not breaks or rnd == opts.sep_rounds or (rnd >= 1 and time_limit is not None and spent >= time_limit):
            if breaks:
                notes.append(f"d_safe still broken along {len(breaks)} (pair, step) after {rnd} separation rounds")
            break
        added = separation_along_steps(tm, breaks)
        notes.append(f"separation round {rnd + 1}: d_safe rows on {added} (pair, step)")
        if added == 0:
            break
    milp_plan = None
    if grid is not None:
        assign = assignment
        p_grid = grid.to_plan(instance, method=f"time-milp(dt={opts.dt:g})", assignment=assign)
        grid_T = offer(p_grid, "time-milp")
        milp_plan = p_grid if grid_T is not None else None
        runs[-1] = replace(runs[-1], plan_verdict="feasible" if grid_T is not None else verdict(instance, p_grid))
        if opts.refine:
            d = retime(instance, grid)
            p_re = grid.to_plan(instance, d, method=f"time-milp(dt={opts.dt:g})+retime", assignment=assign)
            retimed_T = offer(p_re, "time-milp+retime")
            if retimed_T is not None:
                milp_plan, refined_T = p_re, retimed_T
            ex = refine_exact(instance, grid)
            if ex is None:
                notes.append("exact refinement of the MILP's plan failed or was not possible; re-timing kept")
            else:
                p_ex = ex[0].to_plan(instance, ex[1], method=f"time-milp(dt={opts.dt:g})+exact", assignment=assign)
                ex_T = offer(p_ex, "time-milp+exact")
                if ex_T is not None and (refined_T is None or ex_T < refined_T):
                    milp_plan, refined_T = p_ex, ex_T
    if seeds:
        s0 = seeds[0]
        offer(s0.to_plan(instance, method=s0.source, assignment=assignment), s0.source)
        if opts.refine:
            offer(s0.to_plan(instance, retime(instance, s0), method=f"{s0.source}+retime", assignment=assignment),
                  f"{s0.source}+retime")
    upper = best.T if best.plan is not None else None
    lower = t_low
    gap_v, status = close_sandwich(lower, upper, notes, infeasible=bool(runs) and runs[-1].status == "infeasible")
    if runs and runs[0].proven_optimal:
        notes.append("the grid MILP was proven optimal: an optimum of the grid model (an upper bound on P1)")
    options = {"formulation": "time-milp", **opts.to_dict(), "horizon": N, "tour_bounds": None,
               "warm_start": warm_start.method if warm_start is not None else None}
    return TimeSolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best.plan,
        plan_source=best.source, runs=tuple(runs), candidates=tuple(candidates), wall_s=time.perf_counter() - t0,
        options=options, notes=tuple(notes), report=best.report, dt=opts.dt, horizon=N, grid_completion_time=grid_T,
        refined_completion_time=refined_T, horizon_source=hsrc, milp_plan=milp_plan,
        grid=grid if grid_T is not None else None,
    )


@register
class TimeMilp(Method):
    """The time-indexed MILP of P1 as a method: its plan bounds P1 from above; ``T_low`` (region) from below."""

    name = "time-milp"
    summary = "the time-indexed MILP of P1 on a grid of dt seconds (HiGHS): verified P1 plans"
    command = "solve"
    options_type = TimeMilpOptions

    def solve(self, instance: Instance, options: TimeMilpOptions, progress: Progress) -> Outcome:
        res = solve_time_milp(instance, options, progress=progress)
        progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="time-milp: done")
        return outcome_of(self.name, instance, res, "p1-region" if options.assignment == "region" else None)
