"""The options of the exact formulations, each declared once (``seamless.method.option``).

:class:`SolveOptions` holds what every solve takes (time limit, gap,
threads); the mixins hold what several formulations share (the assignment,
the polygon); :class:`StageOptions` is the stage model of P2 that the MILP and
the MINLP both solve. Each formulation's own options extend these in its
module (:class:`StageMilpOptions` here, as the stage MILP's model builder
reads them; ``formulations.minlp.MinlpOptions``;
``formulations.time_milp.TimeMilpOptions``). The command line's flags, the
bench configs' options and the recorded settings are all generated from
these classes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from formulations.mip_solvers import SOLVERS as MILP_SOLVERS
from seamless.method import Options, option
from seamless.plan import ASSIGNMENTS

__all__ = ["SolveOptions", "AssignmentOption", "PolygonOption", "SolverOption", "StageOptions", "StageMilpOptions",
           "VARIANTS", "FLOWS", "BIG_MS", "STAGE_HEURISTICS"]

VARIANTS = ("lower", "upper")
FLOWS = ("single", "multi")
BIG_MS = ("tight", "naive")
#: The planners whose stage plans the sandwich offers for the upper bound.
STAGE_HEURISTICS = ("pmtp", "cstp")


@dataclass(frozen=True)
class SolveOptions(Options):
    """What every solve takes."""

    time_limit: float | None = option(None, "seconds per solver run (none: no limit)", above=0, bench=False)
    gap: float | None = option(None, "relative gap at which the solver stops (none: 0, prove optimality)",
                               low=0, below=1)
    threads: int | None = option(None, "solver threads (none: the solver's default; bench tasks: 1)", low=1)


@dataclass(frozen=True)
class AssignmentOption(Options):
    assignment: str = option("region", "who may serve a CP: region (its owner, eq. 18) or joint (any UAV)",
                             choices=ASSIGNMENTS)


@dataclass(frozen=True)
class PolygonOption(Options):
    polygon: int = option(32, "J, the directions of the polygons that replace Euclidean norms", low=3)


@dataclass(frozen=True)
class SolverOption(Options):
    solver: str = option("highs", "the MILP solver (all three solve the same model file; see formulations/mip_solvers)",
                         choices=MILP_SOLVERS)


@dataclass(frozen=True)
class StageOptions(SolveOptions, AssignmentOption, PolygonOption):
    """The stage model of P2 (docs/model.md section 8), as the MILP and the MINLP solve it."""

    stages: int | None = option(None, "S_max, the number of stage slots (none: K)", low=1)
    d_safe: bool = option(False, "model d_safe at stage positions (disjunctions)")
    motion_only: bool = option(True, "allow stages that serve nothing (off: exactly eq. 24)")
    cuts: bool = option(True, "add the valid inequalities (T_low, tour and hover cuts)")
    symmetry: bool = option(True, "add the symmetry-breaking constraints")
    refine: bool = option(True, "re-optimise every structure found with exact norms (Ipopt)")
    heuristics: tuple[str, ...] = option(STAGE_HEURISTICS, "heuristic stage plans offered for the upper bound",
                                         choices=STAGE_HEURISTICS)
    warm_start: str | None = option(None, "stage plan file that seeds the solve (default: PMTP's plan)",
                                    bench=False, metavar="FILE")


@dataclass(frozen=True)
class StageMilpOptions(StageOptions, SolverOption):
    """The stage MILP and its certified sandwich (``formulations.solve.solve_stage_milp``)."""

    flow: str = option("multi", "backhaul flow: single (one commodity) or multi (one per UAV: tighter)",
                       choices=FLOWS)
    hover_conflict: bool = option(True, "the hover bound over stage groups the backhaul allows")
    joint_bounds: bool = option(False, "joint mode: eq. (28) and the tour cut for the best assignment (K <= 13)")
    oa_rounds: int = option(10, "rounds of tangent cuts where the lower variant's solution breaks an exact norm",
                            low=0)
    big_m: str = option("tight", "range rows: tight (exact big-M per direction) or naive (the textbook model)",
                        choices=BIG_MS)
    hover_sync: bool = option(False, "add the sorted-matching bound on total hover")
    segment_cuts: int = option(0, "windowed flight cuts over up to this many transitions (0: none)", low=0)
    conflicts: bool = option(False, "add the relay-conflict pair cuts")
    backhaul: bool = option(True, "model the backhaul (off: a relaxation, its dual bound only)")
    use_warm_start: bool = option(True, "give the lower variant a MIP start")
    use_tour_bounds: bool = option(True, "put T_low and the tour bounds into the model (region)")
    variants: tuple[str, ...] = option(VARIANTS, "polygon variants to solve", choices=VARIANTS)
    highs_options: Mapping[str, Any] | None = option(None, "options passed to HiGHS as they are (solver highs)")
    time_limit_share: float = option(0.5, "bench tasks: the share of the task's limit each variant's solve gets",
                                     above=0, high=1, cli=False)
