"""The ``seamless`` command line.

Every subcommand has ``--help``. Bad input ends in one line on standard error
and exit status 2; ``verify`` exits 0 for a feasible plan and 1 for an
infeasible one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from seamless.errors import InputError

__all__ = ["main", "register"]

EXIT_OK, EXIT_INFEASIBLE, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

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
    p.add_argument("--config", type=Path, help="JSON file of scenario parameters (and optionally SNs)")
    p.add_argument("--seed", type=int, default=0, help="seed of SN placement and clustering (default 0)")
    p.add_argument("--num-sns", type=int, help="number of SNs (overrides the config)")
    p.add_argument("--out", type=Path, default=Path("out/scenario"), help="output folder (default out/scenario)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _run_scenario(args: argparse.Namespace) -> int:
    import dataclasses

    from seamless.build import build_instance
    from seamless.instance import save_instance
    from seamless.jsonio import read_json
    from seamless.plotting import plot_scenario, save
    from seamless.scenario import (
        ScenarioParams, generate_scenario, load_params, load_scenario, save_scenario,
    )

    t0 = time.perf_counter()
    if args.config is not None and "sns" in read_json(args.config):
        if args.num_sns is not None:
            raise InputError("--num-sns", args.num_sns, f"the config {args.config} fixes its SNs")
        scenario = load_scenario(args.config)
        scenario = dataclasses.replace(scenario, seed=args.seed)
    else:
        params = load_params(args.config) if args.config is not None else ScenarioParams()
        if args.num_sns is not None:
            params = dataclasses.replace(params, num_sns=args.num_sns)
        scenario = generate_scenario(params, seed=args.seed)
    built = build_instance(scenario)
    inst = built.instance
    args.out.mkdir(parents=True, exist_ok=True)
    save_scenario(scenario, args.out / "scenario.json")
    save_instance(inst, args.out / "instance.json")
    ax = plot_scenario(scenario.sns_xy, built.clustering.labels, inst,
                       title=f"{scenario.num_sns} SNs, K = {inst.num_cps} CPs, M = {inst.num_uavs} UAVs (seed {args.seed})")
    save(ax, args.out / "scenario.png")
    summary = {
        "seed": args.seed,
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
            f"{summary['num_sns']} SNs -> K = {summary['num_cps']} CPs ({summary['clustering']}, "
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
    p.add_argument("--times", type=float, nargs="+", help="instants (s) at which to draw the backhaul links")


def _run_plot(args: argparse.Namespace) -> int:
    import numpy as np

    from seamless.instance import load_instance
    from seamless.plan import load_plan
    from seamless.plotting import plot_plan, plot_scenario, save
    from seamless.scenario import load_scenario

    if args.out.suffix.lower() != ".png":
        raise InputError("--out", str(args.out), "expected a .png file")
    inst = load_instance(args.instance)
    sns = load_scenario(args.scenario).sns_xy if args.scenario else None
    if args.plan is not None:
        ax = plot_plan(inst, load_plan(args.plan, inst), times=args.times, sns_xy=sns)
    else:
        if sns is None:
            sns = np.empty((0, 2))
        # without a clustering, colour SNs by their nearest CP
        labels = (
            np.argmin(np.linalg.norm(sns[:, None, :] - inst.cp_xy[None, :, :], axis=2), axis=1)
            if len(sns) and inst.num_cps else np.zeros(len(sns), int)
        )
        ax = plot_scenario(sns, labels, inst)
    save(ax, args.out)
    print(f"wrote {args.out}")
    return EXIT_OK


# ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="seamless", description="Multi-UAV data collection with a seamless backhaul.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands = {
        "scenario": ("make a scenario, cluster it and write its CP instance", _add_scenario, _run_scenario),
        "verify": ("check a plan against an instance in continuous time", _add_verify, _run_verify),
        "plot": ("draw an instance, or a plan on it, as PNG", _add_plot, _run_plot),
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
        return args.run(args)
    except InputError as exc:
        print(f"seamless {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print(f"seamless {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    # run as ``python -m seamless.cli``: extensions register with the imported module, so use its main
    from seamless.cli import main as _main

    sys.exit(_main())
