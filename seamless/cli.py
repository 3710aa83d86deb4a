"""The ``seamless`` command line.

Every subcommand has ``--help``. Bad input ends in one line on standard error
and exit status 2 (an output that cannot be written included; nothing is then
left behind); ``verify`` exits 0 for a feasible plan and 1 for an infeasible
one. When the reader of standard output goes away (``| head -1``) a command
stops quietly with status 141.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from seamless.errors import InputError

__all__ = ["main", "register"]

EXIT_OK, EXIT_INFEASIBLE, EXIT_INPUT = 0, 1, 2
#: Status after Ctrl-C (128 + SIGINT) and after the reader of standard output went away (128 + SIGPIPE),
#: as a shell reports them.
EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 130, 141

# Subcommands other modules add: name -> (add_arguments, run). Kept here so that
# the core does not import the planners; heuristics and formulations register.
_EXTRA: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]] = {}


def register(name: str, help: str, add_arguments, run) -> None:
    """Add a subcommand (used by the planner packages)."""
    _EXTRA[name] = (help, add_arguments, run)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _dump(obj: Any) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


# -- scenario ---------------------------------------------------------------
def _add_scenario(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path,
                   help='JSON file of scenario parameters (docs/model.md section 1), optionally with its SNs ("sns") '
                        'and a "seed"; an unknown field is an error')
    p.add_argument("--seed", type=int,
                   help="seed of SN placement and clustering (default: the config's \"seed\", else 0; "
                        "given, it overrides the config's)")
    p.add_argument("--num-sns", type=int, help="number of SNs (overrides the config)")
    p.add_argument("--k-search", choices=("auto", "sequential"), default="auto",
                   help="how Algorithm 1 finds K: auto (one by one while cheap, then doubling steps and bisection: "
                        "the same K on the paper's scenarios, possibly a larger one at 10,000 SNs) or sequential "
                        "(one by one, Algorithm 1 literally) (default auto)")
    p.add_argument("--out", type=Path, default=Path("out/scenario"),
                   help="output folder of scenario.json, instance.json and scenario.png (default out/scenario); "
                        "all three are written or none")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run_scenario(args: argparse.Namespace) -> int:
    import dataclasses

    from seamless.build import build_instance
    from seamless.jsonio import json_text, mapping, read_json
    from seamless.outputs import check_output, write_outputs
    from seamless.plotting import close, plot_scenario, png_writer
    from seamless.scenario import (
        ScenarioParams, generate_scenario, params_from_dict, scenario_from_dict, scenario_text, seed_from_dict,
    )

    t0 = time.perf_counter()
    files = [args.out / name for name in ("scenario.json", "instance.json", "scenario.png")]
    for f in files:  # refuse an unwritable folder before clustering
        check_output(f, "--out")
    data = mapping(read_json(args.config), str(args.config)) if args.config is not None else {}
    config_seed = seed_from_dict(data)
    seed = args.seed if args.seed is not None else config_seed if config_seed is not None else 0
    if "sns" in data:
        if args.num_sns is not None:
            raise InputError("--num-sns", args.num_sns, f"the config {args.config} fixes its SNs")
        scenario = dataclasses.replace(scenario_from_dict(data, where=str(args.config)), seed=seed)
    else:
        params = params_from_dict(data, where=str(args.config)) if data else ScenarioParams()
        if args.num_sns is not None:
            params = dataclasses.replace(params, num_sns=args.num_sns)
        scenario = generate_scenario(params, seed=seed)
    built = build_instance(scenario, k_search=args.k_search)
    inst = built.instance
    ax = plot_scenario(scenario.sns_xy, built.clustering.labels, inst,
                       title=f"{scenario.num_sns} SNs, K = {inst.num_cps} CPs, M = {inst.num_uavs} UAVs (seed {seed})")
    try:
        write_outputs(zip(files, (scenario_text(scenario), json_text(inst.to_dict()), png_writer(ax)),
                          ("--out",) * 3))
    finally:
        close(ax)
    summary = {
        "seed": seed,
        "num_sns": scenario.num_sns,
        "r_g2u": built.radii.g2u,
        "r_u2u": built.radii.u2u,
        "r_u2b": built.radii.u2b,
        "num_cps": inst.num_cps,
        "num_uavs": inst.num_uavs,
        "cps_per_uav": [len(inst.cps_of(m)) for m in range(inst.num_uavs)],
        "hover_total": float(inst.hover.sum()),
        "clustering": built.clustering.method,
        "clustering_rounds": built.clustering.num_rounds,
        "beta_0_db": scenario.params.beta_0_db,
        "out": str(args.out),
        "wall_s": time.perf_counter() - t0,
    }
    if args.json:
        _dump(summary)
    else:
        print(
            f"{summary['num_sns']} SNs (seed {seed}) -> K = {summary['num_cps']} CPs ({summary['clustering']}, "
            f"{summary['clustering_rounds']} rounds), M = {summary['num_uavs']} UAVs "
            f"(CPs per UAV {summary['cps_per_uav']})\n"
            f"radii: r_G2U {summary['r_g2u']:.2f} m, r_U2U {summary['r_u2u']:.2f} m, "
            f"r_U2B {summary['r_u2b']:.2f} m (beta_0 = {summary['beta_0_db']} dB)\n"
            f"total hover {summary['hover_total']:.2f} s\n"
            f"wrote {args.out}/scenario.json, instance.json, scenario.png"
        )
    return EXIT_OK


# -- verify -----------------------------------------------------------------
def _add_verify(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("plan", type=Path, help="timed plan or stage plan (JSON)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def _run_verify(args: argparse.Namespace) -> int:
    from seamless.instance import load_instance
    from seamless.plan import load_plan
    from seamless.verify import verify

    inst = load_instance(args.instance)
    report = verify(inst, load_plan(args.plan, inst))
    if args.json:
        _dump(report.to_dict())
    else:
        print(report.summary())
    return EXIT_OK if report.feasible else EXIT_INFEASIBLE


# -- plot -------------------------------------------------------------------
def _add_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path, help="CP instance (JSON)")
    p.add_argument("plan", type=Path, nargs="?", help="timed plan or stage plan (JSON)")
    p.add_argument("--out", type=Path, required=True, help="PNG file to write")
    p.add_argument("--scenario", type=Path, help="scenario file: draw its SNs too")
    p.add_argument("--times", type=float, nargs="+",
                   help="instants (s, within [0, T]) at which to draw the backhaul links "
                        "(default 0.2 T, 0.5 T and 0.8 T); needs a plan")


def _run_plot(args: argparse.Namespace) -> int:
    import numpy as np

    from seamless.instance import load_instance
    from seamless.outputs import check_output
    from seamless.plan import StagePlan, load_plan
    from seamless.plotting import plot_plan, plot_scenario, save
    from seamless.scenario import load_scenario

    if args.out.suffix.lower() != ".png":
        raise InputError("--out", str(args.out), "expected a .png file")
    check_output(args.out, "--out")
    if args.times is not None and args.plan is None:
        raise InputError("--times", args.times, "needs a plan to draw")
    inst = load_instance(args.instance)
    sns = load_scenario(args.scenario).sns_xy if args.scenario else None
    if args.plan is not None:
        plan = load_plan(args.plan, inst)
        if isinstance(plan, StagePlan):
            plan = plan.to_plan(inst)
        T = max(float(tr.t[-1]) for tr in plan.uavs)
        for t in args.times or ():
            if not 0 <= t <= T:
                raise InputError("--times", t, f"expected an instant within the mission, [0, {T:.3f}] s")
        ax = plot_plan(inst, plan, times=args.times, sns_xy=sns)
    else:
        from scipy.spatial import cKDTree

        if sns is None:
            sns = np.empty((0, 2))
        # without a clustering, colour SNs by their nearest CP
        labels = cKDTree(inst.cp_xy).query(sns)[1] if len(sns) else np.zeros(0, int)
        ax = plot_scenario(sns, labels, inst)
    save(ax, args.out, "--out")
    print(f"wrote {args.out}")
    return EXIT_OK


# -- generate ---------------------------------------------------------------
#: generate_instance's arguments -> the options that set them (for the errors).
_GENERATE_FLAGS = {"num_cps": "--k", "num_uavs": "--m", "seed": "--seed", "r_u2u": "--r-u2u", "r_u2b": "--r-u2b",
                   "v_max": "--v-max", "d_safe": "--d-safe", "hover": "--hover", "fill": "--fill"}


class _Default:
    """A default of ``generate_instance``, shown by ``--help`` and left to it when running.

    Importing the generator (and numpy) to build the parser would slow the start
    of every command by half a second; the value is looked up only when printed.
    """

    def __init__(self, name: str) -> None:
        self.name = name

    def __str__(self) -> str:
        import inspect

        from seamless.generate import generate_instance

        return str(inspect.signature(generate_instance).parameters[self.name].default)


def _add_generate(p: argparse.ArgumentParser) -> None:
    d = {name: _Default(name) for name in ("r_u2u", "r_u2b", "v_max", "d_safe", "hover", "fill")}
    p.add_argument("--k", type=int, required=True, help="number of CPs K")
    p.add_argument("--m", type=int, required=True, help="number of UAVs M")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--r-u2u", type=float, default=d["r_u2u"], help="UAV-UAV range, m (default: the paper's, %(default)s)")
    p.add_argument("--r-u2b", type=float, default=d["r_u2b"], help="UAV-BS range, m (default: the paper's, %(default)s)")
    p.add_argument("--v-max", type=float, default=d["v_max"], help="speed limit, m/s (default %(default)s)")
    p.add_argument("--d-safe", type=float, default=d["d_safe"], help="safety distance, m (default %(default)s)")
    p.add_argument("--hover", type=float, nargs=2, metavar=("LOW", "HIGH"), default=d["hover"],
                   help="range of the uniform hover times, s (default %(default)s)")
    p.add_argument("--fill", type=float, default=d["fill"],
                   help="CPs lie within this fraction of the rings' reach, in (0, 1] (default %(default)s)")
    p.add_argument("--name", help="instance name (default gen-kK-mM-sSEED, as the bench configs name it)")
    p.add_argument("--out", type=Path, help="instance file to write (default out/NAME.json)")


def _run_generate(args: argparse.Namespace) -> int:
    from seamless.generate import generate_instance
    from seamless.instance import save_instance

    given = {k: getattr(args, k) for k in ("r_u2u", "r_u2b", "v_max", "d_safe", "hover", "fill", "name")}
    kwargs = {k: tuple(v) if k == "hover" else v for k, v in given.items() if not isinstance(v, _Default)}
    try:
        inst = generate_instance(args.k, args.m, args.seed, **kwargs)
    except InputError as exc:  # name the option, not the argument
        raise InputError(_GENERATE_FLAGS.get(exc.field, exc.field), exc.value, exc.reason) from None
    out = args.out if args.out is not None else Path("out") / f"{inst.name}.json"
    save_instance(inst, out, "--out")
    print(f"wrote {out} ({inst.name}: K = {inst.num_cps} CPs, M = {inst.num_uavs} UAVs)")
    return EXIT_OK


# ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="seamless", description="Multi-UAV data collection with a seamless backhaul.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands = {
        "scenario": ("make a scenario, cluster it and write its CP instance", _add_scenario, _run_scenario),
        "verify": ("check a plan against an instance in continuous time", _add_verify, _run_verify),
        "plot": ("draw an instance, or a plan on it, as PNG", _add_plot, _run_plot),
        "generate": ("a seeded random CP instance, the one the bench configs' 'generate' generator makes",
                     _add_generate, _run_generate),
    }
    _load_extensions()
    commands.update(_EXTRA)
    for name, (help_text, add, run) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(run=run)
    return parser


def _load_extensions() -> None:
    """Import the planner packages' command-line modules, where present."""
    from seamless.plugins import import_present

    import_present(("heuristics.cli", "formulations.cli", "benchmarks.cli"))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, not in Python's flush at exit
        return code
    except InputError as exc:
        print(f"seamless {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print(f"seamless {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (``seamless verify ... | head -1``): stop quietly
        _silence_stdout()
        return EXIT_BROKEN_PIPE


def _silence_stdout() -> None:
    """Point standard output at the null device, so that the flush at exit does not fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (captured in a test)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


if __name__ == "__main__":
    # run as ``python -m seamless.cli``: extensions register with the imported module, so use its main
    from seamless.cli import main as _main

    sys.exit(_main())
