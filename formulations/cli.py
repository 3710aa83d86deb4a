"""``seamless solve``: the exact formulations on the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from seamless.cli import EXIT_OK, register

FORMULATIONS = ("stage-milp", "minlp", "time-milp")


def _add_solve(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--formulation", choices=FORMULATIONS, default="stage-milp")
    p.add_argument("--assignment", choices=("region", "joint"), default="region")
    p.add_argument("--time-limit", type=float, help="seconds per MILP solve (default: none)")
    p.add_argument("--gap", type=float, help="relative gap at which HiGHS stops (default 0: prove optimality)")
    p.add_argument("--threads", type=int, help="HiGHS threads")
    p.add_argument("--polygon", type=int, default=32, help="J, directions of the polygons (default 32)")
    p.add_argument("--stages", type=int, help="S_max (default K)")
    p.add_argument("--flow", choices=("single", "multi"), default="multi", help="backhaul flow (default multi)")
    p.add_argument("--d-safe", action=argparse.BooleanOptionalAction, default=False,
                   help="model d_safe at stage positions (default off)")
    p.add_argument("--motion-only", action=argparse.BooleanOptionalAction, default=True,
                   help="allow stages that serve nothing (off: exactly eq. 24)")
    p.add_argument("--hover-conflict", action=argparse.BooleanOptionalAction, default=True,
                   help="stage MILP: the hover bound over stage groups the backhaul allows (default on)")
    p.add_argument("--joint-bounds", action=argparse.BooleanOptionalAction, default=False,
                   help="stage MILP, joint mode: eq. (28) and the tour cut for the best assignment (K <= 13)")
    p.add_argument("--refine", action=argparse.BooleanOptionalAction, default=True,
                   help="refine every structure with exact norms (Ipopt)")
    p.add_argument("--warm-start", type=Path, help="stage plan to seed the lower variant (default: PMTP's)")
    p.add_argument("--dt", type=float, help="time-milp: step length in seconds (required there)")
    p.add_argument("--out", type=Path, help="write the best verified plan (timed plan, JSON)")
    p.add_argument("--stage-out", type=Path, help="write it as a stage plan too")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run_solve(args: argparse.Namespace) -> int:
    from seamless.errors import InputError
    from seamless.instance import load_instance
    from seamless.plan import StagePlan, load_plan, save_plan

    inst = load_instance(args.instance)
    warm = None
    if args.warm_start is not None:
        warm = load_plan(args.warm_start, inst)
        if not isinstance(warm, StagePlan):
            raise InputError("--warm-start", str(args.warm_start), "expected a stage plan file (with 'stages')")
    common = dict(assignment=args.assignment, time_limit=args.time_limit, gap=args.gap, threads=args.threads,
                  polygon=args.polygon, stages=args.stages, d_safe=args.d_safe, motion_only=args.motion_only)
    if args.formulation == "stage-milp":
        from formulations.solve import solve_stage_milp

        res = solve_stage_milp(inst, flow=args.flow, refine=args.refine, warm_start=warm,
                               hover_conflict=args.hover_conflict, joint_bounds=args.joint_bounds, **common)
    elif args.formulation == "time-milp":
        from formulations.time_milp import solve_time_milp

        if args.dt is None:
            raise InputError("--dt", None, "the time-milp formulation needs a step length in seconds")
        if args.stage_out is not None:
            raise InputError("--stage-out", str(args.stage_out), "a time-indexed plan is not a stage plan")
        res = solve_time_milp(inst, dt=args.dt, assignment=args.assignment, time_limit=args.time_limit,
                              gap=args.gap, threads=args.threads, polygon=args.polygon, d_safe=args.d_safe,
                              refine=args.refine, warm_start=warm)
    else:
        from formulations.minlp import solve_minlp

        res = solve_minlp(inst, warm_start=warm, **common)
    if res.plan is not None:
        if args.out is not None:
            save_plan(res.plan.to_plan(inst) if isinstance(res.plan, StagePlan) else res.plan, args.out)
        if args.stage_out is not None:
            save_plan(res.plan, args.stage_out)
    out = res.to_dict()
    if args.json:
        print(json.dumps(out, indent=2, default=str))
    else:
        fmt = lambda x: "n/a" if x is None else f"{x:.3f}"  # noqa: E731
        print(f"{args.formulation} ({args.assignment}): {res.status}; lower {fmt(res.lower_bound)} s, "
              f"upper {fmt(res.upper_bound)} s (from {res.plan_source}), gap "
              f"{'n/a' if res.gap is None else f'{100 * res.gap:.4f} %'}, {res.wall_s:.1f} s")
        print(f"  certified {out['certificate']}")
        for c in res.candidates:
            print(f"  candidate {c.source}: {fmt(c.completion_time)} s, {c.note}")
        for n in res.notes:
            print(f"  note: {n}")
    return EXIT_OK


register("solve", "solve P2 exactly: certified lower and upper bounds", _add_solve, _run_solve)
