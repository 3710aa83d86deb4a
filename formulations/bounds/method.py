"""The strongest proven lower bound of one problem as a method: ``seamless bound --problem P``.

:func:`formulations.bounds.problem_bound` runs the problem's ingredients, each
with its own time limit; the outcome's lower bound is the largest proven one,
and its ``bound_problem`` is the problem asked, so that the runner and the
reports apply it to that problem and every narrower one only
(:data:`seamless.method.NARROWER`).
"""

from __future__ import annotations

import dataclasses
import time

from formulations.bounds import DEFAULTS, INGREDIENTS, check_ingredients, problem_bound
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.method import PROBLEMS, Method, Options, Outcome, Progress, option, register

__all__ = ["ProblemBoundOptions", "ProblemBound"]


@dataclasses.dataclass(frozen=True)
class ProblemBoundOptions(Options):
    """Options of ``seamless bound --problem``."""

    problem: str | None = option(None, "problem to bound (required; p1: free timing, p2: synchronised stages; "
                                 "joint: any UAV serves any CP, region: eq. 18); without it `seamless bound` "
                                 "gives T_low alone", choices=PROBLEMS)
    time_limit: float | None = option(None, "time limit of each ingredient (s); none: until proven", above=0)
    threads: int | None = option(None, "HiGHS threads of each bound MILP (none: HiGHS's default; bench tasks: 1)",
                                 low=1)
    ingredients: tuple[str, ...] | None = option(None, "which ingredients to run (none: the problem's default list, "
                                                 "formulations.bounds.DEFAULTS)", choices=tuple(INGREDIENTS))

    def check(self) -> None:
        if self.problem is None:
            raise InputError("problem", None, f"a problem is required: one of {', '.join(PROBLEMS)}")
        if self.ingredients is not None and not self.ingredients:
            raise InputError("ingredients", [], "name at least one, or leave the option out for the default list")
        check_ingredients(self.problem, self.ingredients or ())

    def chosen(self) -> tuple[str, ...]:
        """The ingredients that run."""
        return tuple(self.ingredients) if self.ingredients else DEFAULTS[self.problem]


@register
class ProblemBound(Method):
    """The strongest lower bound the project proves for ``problem`` (:mod:`formulations.bounds`)."""

    name = "problem-bound"
    summary = "the strongest proven lower bound for one problem (--problem): every valid ingredient, the largest proven"
    command = "bound"
    options_type = ProblemBoundOptions

    def task_options(self, options: Options, time_limit: float) -> Options:
        """A bench task's limit, split in equal shares: one for ``T_low`` and one for each ingredient.

        ``T_low``'s share is the limit of each of its exact TSP solves (one per UAV); at the paper's scale they
        are proven in well under a second, so the task ends within its limit, but a task whose tours run to
        their limits may need ``M`` shares for them (the runner's kill at 1.5 x the limit + 30 s then records
        it as a timeout with the bound it last reported).
        """
        assert isinstance(options, ProblemBoundOptions)
        share = float(time_limit) / (len(options.chosen()) + 1)
        return dataclasses.replace(options, time_limit=share, threads=1 if options.threads is None else options.threads)

    def solve(self, instance: Instance, options: ProblemBoundOptions, progress: Progress) -> Outcome:
        t0 = time.perf_counter()
        pb = problem_bound(instance, options.problem, time_limit=options.time_limit, threads=options.threads,
                           progress=progress.report, ingredients=options.chosen())
        return Outcome(self.name, "ok" if pb.certified else "timeout", "certified" if pb.certified else "uncertified",
                       lower_bound=pb.lower_bound if pb.certified else None, wall_s=time.perf_counter() - t0,
                       bound_problem=options.problem if pb.certified else None, info=pb.to_dict())
