"""P1: a planner for the paper's problem (P1), anytime, every plan verified.

The paper's (P1) lets any UAV serve any CP and lets the UAVs move
independently; PMTP (Algorithm 2) keeps the region division (eq. 18) and
synchronised stages. This planner keeps neither:

1. **Start**: PMTP's stage plan (so the result is never worse than PMTP). Its
   timed plan is the first verified plan.
2. **Asynchrony**: the stage plan becomes a step plan in which a UAV is held
   at a CP only while it collects there; positions and times are then
   re-optimised exactly for the same serving structure and trees (a convex
   program, :mod:`heuristics.p1_steps`): the UAVs wait only where a range, a
   separation or a hover binds.
3. **Search**: an adaptive large neighbourhood search over who collects what,
   with whom and in which order (:mod:`heuristics.p1_lns`), relays placed by
   the exact geometry of :mod:`heuristics.geometry`
   (:mod:`heuristics.p1_place`), every candidate re-optimised as in 2.
4. **Incumbent**: a candidate better than the best goes through better trees
   and the verifier (:func:`seamless.verify.verify`); only verified plans are
   kept, and the best is returned.

With ``assignment="region"`` every CP is served by its region owner, so the
difference between the two modes is what the free association adds and the
difference between PMTP and region mode is what asynchrony (and a better
sequence) buys.

The search stops at ``time_limit`` seconds or after ``iterations`` LNS
iterations, whichever comes first; in region mode also when the best plan is
within a relative ``OPTIMAL_REL`` of ``T_low`` (eq. 28), a proven lower bound
on every region plan, P1's included (it is then optimal to that accuracy). The clock decides nothing else: with a
fixed ``seed`` and ``iterations`` (and a time limit that does not bind) the
plan is the same on every run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from heuristics.base import PlannerMethod, PlanningError
from heuristics.p1_lns import OPERATORS, Candidate, Evaluator, Search, structure_of
from heuristics.p1_steps import from_stage_plan
from seamless.instance import Instance
from seamless.method import Options, Progress, option, register
from seamless.plan import Plan
from seamless.verify import verify

__all__ = ["P1Options", "P1", "plan_p1", "ASSIGNMENTS"]

ASSIGNMENTS = ("joint", "region")
OPTIMAL_REL = 1e-6  # region mode stops within this relative distance of T_low (Ipopt's accuracy)


@dataclass(frozen=True)
class P1Options(Options):
    """Options of the P1 planner."""

    assignment: str = option("joint", "who may collect a CP: joint (any UAV) or region (its owner, eq. 18)",
                             choices=ASSIGNMENTS)
    time_limit: float = option(30.0, "seconds for the whole search (the start is always completed)", above=0)
    iterations: int | None = option(None, "search iterations at most (none: until the time limit)", low=0)
    seed: int = option(0, "seed of the search's random choices", low=0)


def _start(instance: Instance):
    """PMTP's stage plan and ``T_low`` (eq. 28); ``None`` with the reason if PMTP fails."""
    from heuristics.pmtp import plan_pmtp

    try:
        sp, info = plan_pmtp(instance)
    except PlanningError as exc:
        return None, str(exc), None
    return sp, "pmtp", float(info["t_low"])


def plan_p1(instance: Instance, options: P1Options | None = None, /, *,
            progress: Callable[..., None] | None = None, **overrides: Any) -> tuple[Plan, dict[str, Any]]:
    """Plan for (P1); returns the best verified timed plan and what the search did.

    Parameters
    ----------
    instance
        The CP instance.
    options, overrides
        :class:`P1Options`: ``assignment`` (``"joint"``, any UAV serves any
        CP, or ``"region"``, eq. 18), ``time_limit`` (seconds for the whole
        run; the start is always completed), ``iterations`` (search iterations
        at most; ``None``: until the time limit), ``seed`` (of the search's
        random generator).
    progress
        Called as ``progress(incumbent=T, note=...)`` at the first plan and at
        every improvement.

    Raises
    ------
    InputError
        For a bad option.
    PlanningError
        If no start plan can be made.
    """
    o = P1Options.build(options, **overrides)
    assignment, time_limit, iterations, seed = o.assignment, o.time_limit, o.iterations, o.seed
    t0 = time.perf_counter()
    deadline = t0 + float(time_limit)
    stage_plan, note, t_low = _start(instance)
    if stage_plan is None:
        raise PlanningError(f"p1: no start plan: {note}")
    first = replace(stage_plan.to_plan(instance), method="p1", assignment=assignment, extra={})
    rep = verify(instance, first)
    if not rep.feasible:
        raise PlanningError(f"p1: PMTP's plan does not pass the verifier ({rep.violations[0].detail})")
    best_plan, best_T = first, rep.completion_time
    history = [{"completion_time": best_T, "wall_s": time.perf_counter() - t0, "source": "pmtp"}]
    info: dict[str, Any] = {
        "assignment": assignment,
        "seed": seed,
        "first_plan": {"completion_time": best_T, "wall_s": history[0]["wall_s"]},
        "pmtp": best_T,
    }
    if progress is not None:
        progress(incumbent=best_T, note="pmtp")
    ev = Evaluator(instance, assignment)

    def take(cand: Candidate, source: str) -> Candidate | None:
        nonlocal best_plan, best_T
        got = ev.polish(cand)
        if got is None:
            return None
        cand, plan = got
        T = plan.completion_time
        if T >= best_T - 1e-6:
            return None
        best_plan, best_T = replace(plan, method="p1", assignment=assignment), T
        history.append({"completion_time": T, "wall_s": time.perf_counter() - t0, "source": source})
        if progress is not None:
            progress(incumbent=T, note=source)
        return cand

    structure = structure_of(st.serve for st in stage_plan.stages)
    current, start = None, "pmtp"

    def offer(cand: Candidate | None, name: str) -> None:
        """A start candidate: it starts the search if it is the best so far (and becomes the
        incumbent if it also passes the verifier)."""
        nonlocal current, start
        if cand is not None and (current is None or cand.T < current.T - 1e-6):
            current, start = take(cand, name) or cand, name

    starts: dict[str, float | None] = {}
    if structure and time.perf_counter() < deadline:
        # PMTP's own positions and trees, asynchronous; then its structure decoded afresh
        offer(ev.solve(structure, _steps_with_stages(instance, stage_plan, structure)), "pmtp+async")
        if time.perf_counter() < deadline:
            offer(ev.evaluate(structure), "pmtp+decode")
    info["async"] = best_T
    if assignment == "joint" and instance.num_uavs > 1 and instance.num_cps > 1:
        from heuristics.p1_start import sector_structures

        for name, st in sector_structures(instance):
            if time.perf_counter() >= deadline:
                break
            cand = ev.evaluate(st, retree_below=(current.T if current is not None else math.inf) * 1.15)
            starts[name] = None if cand is None else cand.T
            offer(cand, name)
    info["sector_starts"] = starts
    info["start"] = start
    its = 0

    def optimal() -> bool:
        """Region mode at T_low (eq. 28, a proven lower bound for every region plan): nothing to gain."""
        return assignment == "region" and t_low is not None and best_T <= t_low * (1 + OPTIMAL_REL)

    if current is not None:
        search = Search(instance, assignment, ev, current, seed, lambda c: take(c, "lns"))
        while (iterations is None or its < iterations) and time.perf_counter() < deadline and not optimal():
            search.step()
            its += 1
        info["search"] = search.stats | {"weights": {d: float(w) for d, w in zip(OPERATORS, search.weights)}}
    info.update(
        t_low=t_low,
        stopped="optimal: T_low reached" if optimal() else ("iterations" if iterations is not None and its >= iterations
                                                           else "time limit"),
        iterations=its,
        improvements=len(history) - 1,
        history=history,
        counters=dict(ev.count.__dict__),
        completion_time=best_T,
        wall_s=time.perf_counter() - t0,
    )
    return best_plan, info


def _steps_with_stages(instance: Instance, stage_plan, structure):
    """PMTP's own positions and trees as a step plan, its steps labelled by the structure's stages
    (a stage serving nothing, from PMTP's ``d_safe`` repair, joins the stage before it)."""
    sp = from_stage_plan(instance, stage_plan)
    labels = []
    s = -1
    for st in stage_plan.stages:
        if st.serve:
            s += 1
        n = len({float(instance.hover[k]) for _, k in st.serve if instance.hover[k] > 0}) + 1
        labels += [max(s, 0)] * n
    return replace(sp, stage=np.array(labels, dtype=int))


@register
class P1(PlannerMethod):
    """The P1 planner as a method: anytime, every kept plan verified."""

    name = "p1"
    summary = ("the planner for the paper's problem P1: any UAV collects any CP, UAVs move asynchronously; "
               "starts from PMTP and searches (LNS) until its time limit")
    options_type = P1Options

    def plan(self, instance: Instance, options: P1Options, progress: Progress):
        return plan_p1(instance, options, progress=progress)
