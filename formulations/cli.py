"""``seamless solve``: the exact formulations on the command line.

``--formulation`` lists every method of the ``solve`` command (the stage MILP
and the MINLP of P2, the time-indexed MILP of P1); every option of each is a
flag, generated from its options (``seamless.method``). Progress goes to
standard error as each step ends (``--quiet`` silences it); the summary on
standard output says what the bounds certify and why a gap remains.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from seamless.cli import EXIT_OK, register
from seamless.method import (StderrProgress, add_option_flags, flag_names, get_method, method_names, method_types,
                             options_from_args)

DEFAULT_FORMULATION = "stage-milp"


def _add_solve(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("--formulation", choices=method_names("solve"), default=DEFAULT_FORMULATION,
                   help=f"which model (default {DEFAULT_FORMULATION}): "
                        + "; ".join(f"{m.name}: {m.summary}" for m in method_types("solve")))
    p.add_argument("--out", type=Path, help="write the best verified plan (timed plan, JSON)")
    p.add_argument("--stage-out", type=Path,
                   help="write it as a stage plan too (" + ", ".join(
                       m.name for m in method_types("solve") if m.makes_stage_plan) + ")")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    add_option_flags(p, method_types("solve"))


def gap_reason(res, options) -> str | None:
    """Why a positive certified gap remains, in one sentence (``None`` when there is none to explain)."""
    info = res.info
    if res.lower_bound is None:
        if res.upper_bound is None:
            return None
        return ("no lower bound: none is known for P1 in joint mode (see seamless bound)"
                if info.get("options", {}).get("formulation") == "time-milp" else "no proven lower bound")
    if res.gap is None or res.solver_status == "optimal":
        return None
    from formulations.results import LIMIT_STOPS

    runs = info.get("runs", [])
    stopped = [r["variant"] for r in runs if any(w in str(r["status"]) for w in LIMIT_STOPS)]
    if stopped:
        return f"the solve stopped at its time limit ({', '.join(stopped)}): raise --time-limit"
    form = info.get("options", {}).get("formulation")
    if form == "stage-milp":
        return ("every solve finished; the gap is the polygon sandwich: the lower variant's circumscribed "
                f"{options.polygon}-gons admit more than the exact ranges, the upper's inscribed ones less "
                "(raise --polygon to narrow it)")
    if form == "time-milp":
        return ("T_low ignores the backhaul and the grid rounds every step: the interval is between a relaxation "
                "of P1 and a grid plan (refine dt to lower the plan)")
    return "the proven bound and the best verified plan do not meet within the solver's tolerances"


def _run_solve(args: argparse.Namespace) -> int:
    from seamless.errors import InputError
    from seamless.instance import load_instance
    from seamless.jsonio import json_text
    from seamless.outputs import check_outputs, write_outputs

    method = get_method(args.formulation, "solve")
    options = options_from_args(method, args)
    if args.stage_out is not None and not method.makes_stage_plan:
        raise InputError("--stage-out", str(args.stage_out), f"{args.formulation} plans in time steps: its plan "
                         "is not a stage plan")
    check_outputs([(args.out, "--out"), (args.stage_out, "--stage-out")])  # refused before the solve, not after
    inst = load_instance(args.instance)
    progress = StderrProgress(args.formulation) if not args.quiet else None
    with flag_names(method):
        res = method.run(inst, options, progress)
    if res.plan is not None:  # every file asked for, or none
        write_outputs([(args.out, json_text(res.plan.to_dict()), "--out"),
                       (args.stage_out if res.stage_plan is not None else None,
                        json_text(res.stage_plan.to_dict()) if res.stage_plan is not None else "", "--stage-out")])
    out = dict(res.info)
    reason = gap_reason(res, options)
    out["gap_reason"] = reason
    if args.json:
        print(json.dumps(out, indent=2, default=str))
        return EXIT_OK
    fmt = lambda x: "n/a" if x is None else f"{x:.3f}"  # noqa: E731
    assignment = out.get("options", {}).get("assignment")
    print(f"{args.formulation} ({assignment}): {res.solver_status}; lower {fmt(res.lower_bound)} s, "
          f"upper {fmt(res.upper_bound)} s (from {out.get('plan_source')}), gap "
          f"{'n/a' if res.gap is None else f'{100 * res.gap:.4f} %'}, {res.wall_s:.1f} s")
    if reason:
        print(f"  why a gap remains: {reason}")
    print(f"  certified {out['certificate']}")
    for c in out.get("candidates", []):
        print(f"  candidate {c['source']}: {fmt(c['completion_time'])} s, {c['note']}")
    for n in out.get("notes", []):
        print(f"  note: {n}")
    if res.plan is not None and args.out is not None:
        print(f"  wrote {args.out}" + (f" and {args.stage_out}" if args.stage_out is not None else ""))
    return EXIT_OK


register("solve", "solve P2 (stage-milp, minlp) or P1 on a grid (time-milp): certified bounds and the best "
         "verified plan", _add_solve, _run_solve)
