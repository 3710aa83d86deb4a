"""``seamless plan`` and ``seamless bound``: the planners and the bounds on the command line.

Both commands take their methods from the registry (``seamless.method``):
``--method`` lists every method of the command, and every option of every
method is a flag, generated from the method's options.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from seamless.cli import EXIT_INFEASIBLE, EXIT_OK, register
from seamless.method import (StderrProgress, add_option_flags, flag_names, get_method, method_names, method_types,
                             options_from_args)


def _add_plan(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--method", choices=method_names("plan"), required=True,
                   help="; ".join(f"{m.name}: {m.summary}" for m in method_types("plan")))
    p.add_argument("--out", type=Path, required=True, help="plan file to write (JSON, docs/model.md section 5)")
    p.add_argument("--stage-out", type=Path,
                   help="also write the stage plan with its trees ("
                        + ", ".join(m.name for m in method_types("plan") if m.makes_stage_plan) + ")")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    add_option_flags(p, method_types("plan"))


def _run_plan(args: argparse.Namespace) -> int:
    from seamless.errors import InputError
    from seamless.instance import load_instance
    from seamless.jsonio import json_text
    from seamless.outputs import check_outputs, write_outputs

    method = get_method(args.method, "plan")
    options = options_from_args(method, args)
    if args.stage_out is not None and not method.makes_stage_plan:
        raise InputError("--stage-out", str(args.stage_out), f"{args.method} makes no stage plan (it plans in "
                         "continuous time); leave --stage-out out")
    check_outputs([(args.out, "--out"), (args.stage_out, "--stage-out")])  # refused before planning, not after
    inst = load_instance(args.instance)
    progress = StderrProgress(args.method) if not args.quiet else None
    with flag_names(method):
        res = method.run(inst, options, progress)
    if res.plan is None:
        print(f"seamless plan: {res.error}")
        return EXIT_INFEASIBLE
    write_outputs([(args.out, json_text(res.plan.to_dict()), "--out"),  # both or neither
                   (args.stage_out, json_text(res.stage_plan.to_dict()) if args.stage_out else "", "--stage-out")])
    times = res.times
    out = {
        "method": args.method,
        "instance": inst.name,
        "completion_time": times.completion_time,
        "hover_time": times.hover_time,
        "flight_time": times.flight_time,
        "wall_s": res.wall_s,
        "feasible": res.report.feasible,
        "margins": dict(res.report.margins.__dict__),
        "options": options.to_dict(),
        "info": dict(res.info),
    }
    for key in ("first_plan", "improvements"):  # what anytime planners say of their search
        if key in res.info:
            out[key] = res.info[key]
    if args.json:
        print(json.dumps(out, indent=2, default=str))
    else:
        print(
            f"{args.method}: completion time {out['completion_time']:.3f} s "
            f"(collecting {out['hover_time']:.3f} s, other {out['flight_time']:.3f} s), "
            f"planned in {out['wall_s']:.3f} s, verified feasible; wrote {args.out}"
            + (f" and {args.stage_out}" if args.stage_out is not None else "")
        )
    return EXIT_OK


def _add_bound(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_option_flags(p, method_types("bound"))


def _run_bound(args: argparse.Namespace) -> int:
    from seamless.errors import InputError
    from seamless.instance import load_instance

    method = get_method("problem-bound" if hasattr(args, "opt_problem") else "bound", "bound")
    own = {spec.name for spec in method.options_type.specs()}
    for key, value in vars(args).items():
        if key.startswith("opt_") and key[4:] not in own:
            raise InputError("--" + key[4:].replace("_", "-"), value, "needs --problem (an option of the problem bounds)")
    options = options_from_args(method, args)
    with flag_names(method):
        res = method.run(load_instance(args.instance), options)
    info = res.info
    if args.json:
        print(json.dumps(dict(info), indent=2, default=str))
    elif method.name == "problem-bound":
        tl = info["t_low"]
        print(f"{info['problem']}: optimum >= {info['lower_bound']:.3f} s (certified: {info['certified']}; "
              f"{info['wall_s']:.1f} s)")
        for part in info["parts"]:
            value = "none" if part["value"] is None else f"{part['value']:.3f} s"
            print(f"  {part['name']}: {value} ({'proven' if part['proven'] else 'not proven'}, "
                  f"{part['wall_s']:.1f} s)")
        used = any(p["name"] == "t-low" for p in info["parts"])
        print(f"  T_low = {tl['t_low']:.3f} s (certified: {tl['certified']}; "
              + ("an ingredient above)" if used else "not an ingredient here)"))
    else:
        print(f"T_low = {info['t_low']:.3f} s (UAV {info['slowest_uav']}; certified: {info['certified']}, "
              f"every tour proven optimal: {info['tours_optimal']})")
        for u in info["per_uav"]:
            print(f"  UAV {u['uav']}: {u['num_cps']} CPs, tour >= {u['tour_lower_bound']:.3f} m, "
                  f"hover {u['hover']:.3f} s, T_m = {u['t_tsp']:.3f} s")
    return EXIT_OK


register("plan", "plan with one of the planners and verify the plan", _add_plan, _run_plan)
register("bound", "certified lower bounds on the optimum (T_low of eq. 28; --problem: the strongest for a problem)", _add_bound, _run_bound)
