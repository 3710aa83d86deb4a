"""The strongest lower bound the project proves for each of the four problems (docs/model.md section 11).

:func:`problem_bound` runs every *ingredient* valid for the problem asked, each
alone with its own time limit, and returns the largest proven value. An
ingredient is one relaxation, in one module, whose docstring says which plans it
bounds and why:

===========================  ==============  ==========================================================
ingredient                   widest problem  relaxation (module)
===========================  ==============  ==========================================================
``collection-lp-joint``      p1-joint        only connectable CP sets collected at once, fractional (collection)
``no-backhaul``              p1-joint        min-max closed tours over every assignment (flight)
``occupancy-joint``          p1-joint        the same plus ``M - i`` UAVs at most beyond ``R_i`` (flight)
``collection-lp-region``     p1-region       the collection LP with owners (collection)
``t-low``                    p1-region       eq. (28) with proven tours (:mod:`heuristics.bound`)
``occupancy-region``         p1-region       tours and occupancy with every CP by its owner (flight)
``hover-conflict-joint``     p2-joint        stages collect connectable sets for their longest hover (collection)
``p2-flight-joint``          p2-joint        ``H_conf`` + min-max transition flight with occupancy (flight)
``stage-milp-joint``         p2-joint        dual bound of the stage MILP's lower variant (:mod:`formulations.solve`)
``hover-conflict-region``    p2-region       as above, owners
``p2-flight-region``         p2-region       as above, owners
``stage-milp-region``        p2-region       as above, owners
===========================  ==============  ==========================================================

A bound of a wider problem holds for every narrower one
(:data:`seamless.method.NARROWER`), so a problem gets the ingredients of every
problem that contains it. By default an ingredient is skipped where a region
ingredient dominates it (T_low over no-backhaul, region occupancy over joint,
region groups over joint ones: a fixed assignment is one of the assignments the
joint relaxation minimises over); ``ingredients`` names exactly which to run.
``T_low`` never enters ``p1-joint`` or ``p2-joint``. The stage MILP's dual
bound is, like every stage-MILP certificate of the project, for stage plans of
at most ``S_max = K`` stages and one tree per transition; every other
ingredient holds for every plan of its problem.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from formulations.bounds.common import Part
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import NARROWER, PROBLEMS

__all__ = ["PROBLEMS", "INGREDIENTS", "DEFAULTS", "Part", "ProblemBound", "problem_bound", "ingredients_for",
           "check_ingredients"]

_NARROWER = NARROWER

#: ingredient name -> the widest problem it bounds
INGREDIENTS = {
    "collection-lp-joint": "p1-joint",
    "no-backhaul": "p1-joint",
    "occupancy-joint": "p1-joint",
    "collection-lp-region": "p1-region",
    "t-low": "p1-region",
    "occupancy-region": "p1-region",
    "hover-conflict-joint": "p2-joint",
    "p2-flight-joint": "p2-joint",
    "stage-milp-joint": "p2-joint",
    "hover-conflict-region": "p2-region",
    "p2-flight-region": "p2-region",
    "stage-milp-region": "p2-region",
}

#: what each problem runs by default: the ingredients valid for it, less those a region ingredient dominates (module
#: docstring); some in a list still dominate others of it (occupancy-joint over no-backhaul), so both are measured
DEFAULTS = {
    "p1-joint": ("collection-lp-joint", "no-backhaul", "occupancy-joint"),
    "p1-region": ("collection-lp-region", "t-low", "occupancy-region"),
    "p2-joint": ("collection-lp-joint", "no-backhaul", "occupancy-joint", "hover-conflict-joint", "p2-flight-joint",
                 "stage-milp-joint"),
    "p2-region": ("collection-lp-region", "t-low", "occupancy-region", "hover-conflict-region", "p2-flight-region",
                  "stage-milp-region"),
}


def check_ingredients(problem: str, names: Sequence[str]) -> None:
    """An :class:`InputError` for the first name that is no ingredient, or none valid for ``problem``."""
    valid = ingredients_for(problem)
    for n in names:
        if n not in INGREDIENTS:
            raise InputError("ingredients", n, f"unknown ingredient; known: {', '.join(INGREDIENTS)}")
        if n not in valid:
            raise InputError("ingredients", n, f"not valid for {problem}: it bounds {INGREDIENTS[n]}")


def ingredients_for(problem: str) -> tuple[str, ...]:
    """Every ingredient valid for ``problem`` (its widest problem contains it)."""
    return tuple(name for name, widest in INGREDIENTS.items() if problem in _NARROWER[widest])


@dataclass(frozen=True)
class ProblemBound:
    """The best proven lower bound on ``problem``'s optimum and every ingredient's result.

    ``lower_bound`` is the largest value among the proven parts valid for the
    problem; ``certified`` says it rests only on proven results (optima at zero
    gap, or solver dual bounds). ``t_low`` is :func:`heuristics.bound.lower_bound`'s
    result, with its own certification, reported for every problem (it enters
    ``lower_bound`` only for the region problems).
    """

    problem: str
    lower_bound: float
    certified: bool
    parts: tuple[Part, ...]
    wall_s: float
    t_low: object  # heuristics.bound.LowerBound

    def to_dict(self) -> dict:
        return {
            "problem": self.problem,
            "lower_bound": self.lower_bound,
            "certified": self.certified,
            "parts": [p.to_dict() for p in self.parts],
            "wall_s": self.wall_s,
            "t_low": self.t_low.to_dict(),
        }


def _run(name: str, instance: Instance, time_limit: float | None, threads: int | None, t_low) -> Part:
    from formulations.bounds.collection import collection_lp_bound, hover_conflict_part
    from formulations.bounds.flight import no_backhaul_bound, occupancy_bound, p2_flight_bound

    kw = dict(time_limit=time_limit, threads=threads)
    if name.startswith("collection-lp-"):
        return collection_lp_bound(instance, assignment=name.rsplit("-", 1)[1], **kw)
    if name == "no-backhaul":
        return no_backhaul_bound(instance, **kw)
    if name.startswith("occupancy-"):
        return occupancy_bound(instance, assignment=name.rsplit("-", 1)[1], **kw)
    if name.startswith("hover-conflict-"):
        return hover_conflict_part(instance, assignment=name.rsplit("-", 1)[1])
    if name.startswith("p2-flight-"):
        return p2_flight_bound(instance, assignment=name.rsplit("-", 1)[1], **kw)
    if name == "t-low":
        lb, wall = t_low
        return Part("t-low", lb.t_low if lb.certified else None, bool(lb.certified), wall, _NARROWER["p1-region"],
                    lb.tours_optimal, f"UAV {lb.slowest}; every tour proven optimal: {lb.tours_optimal}")
    if name.startswith("stage-milp-"):
        return _stage_milp(instance, name.rsplit("-", 1)[1], time_limit, threads)
    raise AssertionError(name)


def _stage_milp(instance: Instance, assignment: str, time_limit: float | None, threads: int | None) -> Part:
    """The dual bound of the stage MILP's lower variant (every norm by the circumscribed polygon: a relaxation)."""
    from formulations.solve import solve_stage_milp

    t0 = time.perf_counter()
    res = solve_stage_milp(instance, assignment=assignment, time_limit=time_limit, threads=threads,
                           variants=("lower",), refine=False, heuristics=("pmtp",))
    run = res.runs[0] if res.runs else None
    value = None if run is None or run.bound is None or not math.isfinite(run.bound) else float(run.bound)
    return Part(f"stage-milp-{assignment}", value, value is not None, time.perf_counter() - t0,
                _NARROWER[f"p2-{assignment}"], bool(run is not None and run.proven_optimal),
                f"lower variant {run.status if run else 'not run'}; at most S_max = {max(instance.num_cps, 1)} stages")


def problem_bound(instance: Instance, problem: str, *, time_limit: float | None = None, threads: int | None = None,
                  progress: Callable[..., None] | None = None,
                  ingredients: Sequence[str] | None = None) -> ProblemBound:
    """The strongest lower bound the project proves for ``problem`` (module docstring).

    ``time_limit`` (s) applies to each ingredient that runs a MILP or LP (the
    tours, the collection LP, the stage MILP) and to each exact TSP of ``T_low``
    (one per UAV); the hover-conflict ingredients keep the stage MILP's own
    fixed limit for their set partitioning. ``threads`` applies to the bound
    MILPs (the TSP solves of ``T_low`` use HiGHS's default). ``progress(incumbent=None,
    bound=..., note=...)`` hears the best bound after each ingredient.
    ``ingredients`` (default :data:`DEFAULTS`) picks which to run; each must be
    valid for the problem.
    """
    from formulations.bounds.method import ProblemBoundOptions  # its checks, one line per bad field
    from heuristics.bound import lower_bound

    opts = ProblemBoundOptions(problem=problem, time_limit=time_limit, threads=threads,
                               ingredients=None if ingredients is None else tuple(ingredients))
    names = opts.chosen()
    t0 = time.perf_counter()
    lb = lower_bound(instance, time_limit=time_limit)
    t_low = (lb, time.perf_counter() - t0)
    parts: list[Part] = []
    best: Part | None = None
    for n in names:
        part = _run(n, instance, time_limit, threads, t_low)
        parts.append(part)
        if part.proven and part.value is not None and (best is None or part.value > best.value):
            best = part
        if progress is not None:
            progress(incumbent=None, bound=None if best is None else best.value, note=n)
    return ProblemBound(problem=problem, lower_bound=0.0 if best is None else float(best.value),
                        certified=best is not None, parts=tuple(parts), wall_s=time.perf_counter() - t0, t_low=lb)
