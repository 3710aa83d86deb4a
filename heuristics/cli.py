"""``seamless plan`` and ``seamless bound``: the planners on the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from seamless.cli import EXIT_INFEASIBLE, EXIT_OK, register

METHOD_NAMES = ("pmtp", "ttp", "cstp", "p1")


def _add_plan(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--method", choices=METHOD_NAMES, required=True, help="planner")
    p.add_argument("--out", type=Path, required=True, help="plan file to write (JSON, MODEL.md section 5)")
    p.add_argument("--stage-out", type=Path, help="also write the stage plan with its trees (PMTP, CSTP)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run_plan(args: argparse.Namespace) -> int:
    from heuristics.base import PlanningError, run_method
    from seamless.instance import load_instance
    from seamless.plan import save_plan

    inst = load_instance(args.instance)
    try:
        res = run_method(args.method, inst)
    except PlanningError as exc:
        print(f"seamless plan: {exc}")
        return EXIT_INFEASIBLE
    save_plan(res.plan, args.out)
    if args.stage_out is not None and res.stage_plan is not None:
        save_plan(res.stage_plan, args.stage_out)
    out = {
        "method": args.method,
        "instance": inst.name,
        "completion_time": res.times.completion_time,
        "hover_time": res.times.hover_time,
        "flight_time": res.times.flight_time,
        "wall_s": res.wall_s,
        "feasible": res.report.feasible,
        "margins": {k: v for k, v in res.report.margins.__dict__.items()},
        "info": res.info,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{args.method}: completion time {out['completion_time']:.3f} s "
            f"(collecting {out['hover_time']:.3f} s, other {out['flight_time']:.3f} s), "
            f"planned in {out['wall_s']:.3f} s, verified feasible; wrote {args.out}"
        )
    return EXIT_OK


def _add_bound(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--time-limit", type=float, help="time limit of each exact TSP solve (s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run_bound(args: argparse.Namespace) -> int:
    from heuristics.bound import lower_bound
    from seamless.errors import InputError
    from seamless.instance import load_instance

    if args.time_limit is not None and not args.time_limit > 0:
        raise InputError("--time-limit", args.time_limit, "must be positive")
    lb = lower_bound(load_instance(args.instance), time_limit=args.time_limit)
    if args.json:
        print(json.dumps(lb.to_dict(), indent=2))
    else:
        print(f"T_low = {lb.t_low:.3f} s (UAV {lb.slowest}; certified: {lb.certified}, "
              f"every tour proven optimal: {lb.tours_optimal})")
        for u in lb.per_uav:
            print(f"  UAV {u.uav}: {len(u.cps)} CPs, tour >= {u.tour_lower_bound:.3f} m, hover {u.hover:.3f} s, "
                  f"T_m = {u.t_tsp:.3f} s")
    return EXIT_OK


register("plan", "plan with one of the paper's methods and verify the plan", _add_plan, _run_plan)
register("bound", "the certified lower bound T_low of eq. (28)", _add_bound, _run_bound)
