"""The paper's simulation (section IV), reproduced through the benchmark runner: Fig. 2 and Fig. 3.

``seamless reproduce`` (or ``python -m benchmarks.reproduce``) maps its options
onto a runner config, runs it with :func:`benchmarks.runner.run_bench` into
``OUT/bench/`` (the runner's rows are the only cache: a rerun resumes and
recomputes nothing), and turns the rows into the comparison report
(``OUT/README.md``, :mod:`benchmarks.paper_report`), its tables and its
figures. Nothing here runs a method outside the runner, except the plans the
Fig. 2 panels draw (rows keep no plans), whose completion times are checked
against the rows.

Experiments (``--experiments``, comma-separated, default all):

``a``
    8 km x 8 km, 1000 SNs, the paper's parameters (Algorithm 1 as written,
    ``clustering="kmeans"``), seeds ``0..S-1``: K, M, TTP, CSTP, PMTP and
    T_low per seed; the Fig. 2 panels for seed 0.
``clustering``
    The same with ``clustering="balanced"`` (size-capped k-means), and for
    both clusterings the K that the capacity alone and the radius alone stop
    at (the runner's ``clustering-limits`` method, ``benchmarks.diagnostics``).
``b``
    Completion time against the number of SNs, 200..1400 step 200.
``c``
    Completion time against ``gamma_G2U_th``, 10..30 dB step 2.5 dB.
``beta``
    The unknown ``beta_0``: -42..-34 dB step 1 dB and -38.5 dB,
    ``--beta-seeds`` seeds (default 5), both clusterings.
``calibrated``
    At ``beta_0 = CALIBRATED_BETA`` (-38.5 dB): (a) with both clusterings and
    (b) with ``clustering="balanced"``.

Every run of an experiment is one (scenario parameters, seed). In the config
each distinct scenario is one ``[[instances]]`` family named by its
parameters (only those that differ from the paper's, so that a scenario has
the same recipe, hence the same task keys, whichever experiments name it: the
paper's point is in a, b, c and beta and is run once). The methods are
``bound`` (T_low of eq. 28), ``pmtp``, ``ttp`` and ``cstp`` on every scenario an
experiment plans on, and ``clustering-limits`` on the scenarios of
experiment ``clustering``. ``benchmarks/configs/paper.toml`` is the config of
the default command, written by this module (:func:`write_paper_toml`).

Run: ``seamless reproduce`` (everything, 20 seeds, 2 workers; about 4,000 s
of compute on 2 cores), or e.g. ``seamless reproduce --out out/repro --seeds
1 --experiments a`` for a look.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["EXPERIMENTS", "METHODS", "REGION_METHODS", "Job", "jobs_for", "canonical_params", "paper_config",
           "config_toml", "write_paper_toml", "add_arguments", "parse_args", "run", "main"]

METHODS: tuple[str, ...] = ("ttp", "cstp", "pmtp")
#: Methods with region assignment: T_low (eq. 28) bounds them from below. TTP is "joint".
REGION_METHODS: tuple[str, ...] = ("cstp", "pmtp")
EXPERIMENTS: tuple[str, ...] = ("a", "clustering", "b", "c", "beta", "calibrated")

NUM_SNS_GRID: tuple[int, ...] = tuple(range(200, 1401, 200))
GAMMA_GRID: tuple[float, ...] = tuple(10.0 + 2.5 * i for i in range(9))
BETA_GRID: tuple[float, ...] = tuple(sorted([float(b) for b in range(-42, -33)] + [-38.5]))
#: The beta_0 (dB) at which Algorithm 1 with size-capped clusters gives about the paper's 19 clusters and
#: 3 UAVs: picked from the 5-seed sweep (-39 dB: K 19.8, -38 dB: K 17.8, both M = 3 on every seed).
CALIBRATED_BETA = -38.5
BETA_CLUSTERINGS: tuple[str, ...] = ("kmeans", "balanced")

DEFAULT_OUT = Path("out/reproduction")
#: Where the committed reproduction lives (give it as --out to update it).
COMMITTED_OUT = Path("results/reproduction")
#: Seconds per task: far above what any run here needs (the slowest, TTP at 111 CPs, takes about a minute).
TIME_LIMIT = 600.0
PAPER_TOML = Path(__file__).resolve().parent / "configs" / "paper.toml"


# -- experiments and their runs ------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Job:
    """One run an experiment needs: scenario overrides (on top of ``base``) and a seed.

    ``param`` names the swept quantity and ``value`` its value (``"paper"`` and
    ``None`` for the single points). ``kind`` is ``"run"`` (T_low and the three
    planners) or ``"limits"`` (Algorithm 1's limits, ``clustering-limits``).
    """

    experiment: str
    param: str
    value: float | None
    seed: int
    overrides: tuple[tuple[str, Any], ...]
    kind: str = "run"

    def params(self, base: dict[str, Any] | None = None):
        from seamless.scenario import ScenarioParams

        return ScenarioParams(**(dict(base or {}) | dict(self.overrides)))

    def scenario(self, base: dict[str, Any] | None = None) -> tuple[str, int]:
        """What identifies the run's instance: its canonical parameters (JSON) and seed."""
        return json.dumps(canonical_params(self.params(base)), sort_keys=True), self.seed


def jobs_for(experiment: str, seeds: int, beta_seeds: int = 5,
             grids: dict[str, Sequence[Any]] | None = None) -> list[Job]:
    """The runs of one experiment. ``grids`` may replace a sweep's values (tests, quick looks)."""
    grids = grids or {}
    out: list[Job] = []
    if experiment == "a":
        out = [Job("a", "paper", None, s, (("clustering", "kmeans"),)) for s in range(seeds)]
    elif experiment == "clustering":
        out = [Job("clustering", "paper", None, s, (("clustering", "balanced"),)) for s in range(seeds)]
        out += [Job("clustering", "paper", None, s, (("clustering", c),), kind="limits")
                for c in BETA_CLUSTERINGS for s in range(seeds)]
    elif experiment == "b":
        for n in grids.get("b", NUM_SNS_GRID):
            out += [Job("b", "num_sns", float(n), s, (("num_sns", int(n)),)) for s in range(seeds)]
    elif experiment == "c":
        for g in grids.get("c", GAMMA_GRID):
            out += [Job("c", "gamma_g2u_db", float(g), s, (("gamma_g2u_db", float(g)),)) for s in range(seeds)]
    elif experiment == "calibrated":
        # (a) at the calibrated beta_0 with both clusterings, and (b) there with size-capped clusters;
        # the 1000-SN point of the sweep is the (a) run with "balanced".
        out = [Job("calibrated", "paper", None, s, (("beta_0_db", CALIBRATED_BETA), ("clustering", "kmeans")))
               for s in range(seeds)]
        for n in grids.get("calibrated", NUM_SNS_GRID):
            out += [Job("calibrated", "num_sns", float(n), s,
                        (("num_sns", int(n)), ("beta_0_db", CALIBRATED_BETA), ("clustering", "balanced")))
                    for s in range(seeds)]
    elif experiment == "beta":
        for c in grids.get("beta_clustering", BETA_CLUSTERINGS):
            for b in grids.get("beta", BETA_GRID):
                out += [Job("beta", "beta_0_db", float(b), s, (("beta_0_db", float(b)), ("clustering", c)))
                        for s in range(min(seeds, beta_seeds))]
    else:
        from seamless.errors import InputError

        raise InputError("--experiments", experiment, f"unknown experiment; known: {', '.join(EXPERIMENTS)}")
    return out


def all_jobs(experiments: Sequence[str], seeds: int, beta_seeds: int = 5,
             grids: dict[str, Sequence[Any]] | None = None) -> list[Job]:
    """Every job of the chosen experiments, in the order of :data:`EXPERIMENTS`."""
    return [j for e in EXPERIMENTS if e in experiments for j in jobs_for(e, seeds, beta_seeds, grids)]


def canonical_params(params) -> dict[str, Any]:
    """The scenario parameters that differ from the paper's (``ScenarioParams()``), as their type says."""
    from seamless.scenario import ScenarioParams, params_to_dict

    here, paper = params_to_dict(params), params_to_dict(ScenarioParams())
    return {k: v for k, v in sorted(here.items()) if v != paper[k]}


def _family_name(params: dict[str, Any], kinds: frozenset[str]) -> str:
    name = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()) or "paper"
    return name if kinds != frozenset({"limits"}) else f"{name} (limits only)"


def paper_config(jobs: Sequence[Job], base: dict[str, Any] | None = None, *, name: str = "paper",
                 time_limit: float = TIME_LIMIT) -> dict[str, Any]:
    """The runner config (as parsed TOML) that runs every job once.

    One family per distinct (scenario parameters, what is run on it), with the
    seeds that need it; the planners and ``bound`` on the families of ``run``
    jobs, ``clustering-limits`` on those of ``limits`` jobs.
    """
    need: dict[tuple[str, int], set[str]] = {}
    for j in jobs:
        need.setdefault(j.scenario(base), set()).add(j.kind)
    families: dict[tuple[str, frozenset[str]], list[int]] = {}
    for (params, seed), kinds in need.items():
        families.setdefault((params, frozenset(kinds)), []).append(seed)
    fams, runs, limits = [], [], []
    for (params, kinds), seeds in families.items():
        p = json.loads(params)
        fam = _family_name(p, kinds)
        fams.append({"family": fam, "generator": "scenario", "params": p, "seeds": sorted(seeds)})
        if "run" in kinds:
            runs.append(fam)
        if "limits" in kinds:
            limits.append(fam)
    methods: list[dict[str, Any]] = []
    for m in ("bound", "pmtp", "ttp", "cstp"):
        if runs:
            methods.append({"method": m} | ({"families": runs} if len(runs) < len(fams) else {}))
    if limits:
        methods.append({"method": "clustering-limits"} | ({"families": limits} if len(limits) < len(fams) else {}))
    return {"name": name, "description": "The paper's simulation (section IV): T_low, PMTP, TTP and CSTP on the "
                                         "scenarios of the chosen experiments; Algorithm 1's limits on the paper's "
                                         "point (benchmarks.reproduce).",
            "time_limit": float(time_limit), "instances": fams, "methods": methods}


# -- a small TOML writer for these configs (tomllib only reads) ---------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def config_toml(cfg: dict[str, Any], header: str = "") -> str:
    """``cfg`` (top-level values, ``[[instances]]``, ``[[methods]]``, ``[report]``) as TOML text."""
    lines = [f"# {x}" if x else "#" for x in header.splitlines()]
    tables = ("instances", "methods", "report")
    lines += [f"{k} = {_toml_value(v)}" for k, v in cfg.items() if k not in tables]
    for key in ("instances", "methods"):
        for t in cfg.get(key, []):
            lines += ["", f"[[{key}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    if cfg.get("report"):
        lines += ["", "[report]"] + [f"{k} = {_toml_value(v)}" for k, v in cfg["report"].items()]
    return "\n".join(lines) + "\n"


PAPER_HEADER = """The paper's simulation (section IV) through the runner: every run of `seamless reproduce` with its
defaults (all experiments, 20 seeds, beta_0 on 5 seeds). Written by benchmarks.reproduce.write_paper_toml;
do not edit by hand (tests/benchmarks/test_reproduce.py checks that it matches). One family per distinct
scenario (its parameters where they differ from the paper's); `seamless reproduce` runs exactly these
tasks and writes the comparison report from their rows. About 560 scenarios, 2,280 tasks."""


def write_paper_toml(path: Path = PAPER_TOML) -> Path:
    """Write the config of the default ``seamless reproduce`` to ``path``."""
    text = config_toml(paper_config(all_jobs(EXPERIMENTS, 20, 5)), PAPER_HEADER)
    path.write_text(text)
    return path


# -- the command line ------------------------------------------------------------------------------------
def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, got {v}")
    return v


def _experiments(text: str) -> list[str]:
    names = [e.strip() for e in text.split(",") if e.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected at least one experiment")
    for e in names:
        if e not in EXPERIMENTS:
            raise argparse.ArgumentTypeError(f"unknown experiment {e!r}; known: {','.join(EXPERIMENTS)}")
    return names


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``seamless reproduce`` (and ``python -m benchmarks.reproduce``)."""
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help=f"output folder (default {DEFAULT_OUT}; the committed results are {COMMITTED_OUT}: give "
                        "that to update them); the runner's rows, results and config go to OUT/bench/")
    p.add_argument("--seeds", type=_positive_int, default=20, metavar="N", help="seeds 0..N-1 per point (default 20)")
    p.add_argument("--beta-seeds", type=_positive_int, default=5, metavar="N",
                   help="seeds per beta_0 value (default 5, at most --seeds)")
    p.add_argument("--experiments", type=_experiments, default=list(EXPERIMENTS), metavar="LIST",
                   help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    p.add_argument("--workers", type=_positive_int, default=2, metavar="N",
                   help="workers of the runner's local Dask cluster (default 2)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler to use instead of a local cluster")
    p.add_argument("--quick", action="store_true", help="a look, not the results: 2 seeds (and 2 per beta_0)")
    p.add_argument("--fresh", action="store_true",
                   help="delete OUT/bench/rows (the runner's stored rows) first, so that every task runs again")
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2 (as the seamless command line)
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    ap = _Parser(prog="python -m benchmarks.reproduce", description=__doc__.splitlines()[0])
    add_arguments(ap)
    return finish_args(ap.parse_args(argv))


def finish_args(args: argparse.Namespace) -> argparse.Namespace:
    if args.quick:
        args.seeds, args.beta_seeds = 2, 2
    args.beta_seeds = min(args.beta_seeds, args.seeds)
    return args


# -- running -----------------------------------------------------------------------------------------------
def _check_out(out: Path) -> None:
    from seamless.errors import InputError

    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "is a file, not a folder")
    try:
        (out / "bench").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", str(out), f"cannot make the folder: {exc.strerror or exc}") from None


def run(args: argparse.Namespace, *, base: dict[str, Any] | None = None,
        grids: dict[str, Sequence[Any]] | None = None, command: str | None = None):
    """Run the chosen experiments through the runner and write every output under ``args.out``.

    Returns the per-run table (``runs.csv``). ``base`` (parameter overrides
    under every run, e.g. a smaller area) and ``grids`` (replacement sweep
    values) are for tests and quick looks; the README's command line records
    them when used.
    """
    import shutil

    from benchmarks.config import config_from_dict
    from benchmarks.runner import plan_run, run_bench
    from benchmarks.store import ResultStore
    from seamless.jsonio import write_json

    out: Path = args.out
    _check_out(out)
    if out == DEFAULT_OUT:
        print(f"reproduce: results go to {out} (the default; --out {COMMITTED_OUT} updates the committed results)",
              file=sys.stderr)
    bench = out / "bench"
    if args.fresh and (bench / "rows").is_dir():
        print(f"--fresh: removing {bench / 'rows'}", file=sys.stderr)
        shutil.rmtree(bench / "rows")
    jobs = all_jobs(args.experiments, args.seeds, args.beta_seeds, grids)
    cfg_dict = paper_config(jobs, base)
    (bench / "config.toml").write_text(config_toml(cfg_dict, "The runner config of the command in OUT/README.md "
                                                            "(benchmarks.reproduce.paper_config)."))
    cfg = config_from_dict(cfg_dict, path=str(bench / "config.toml"))
    if command is None:
        command = "seamless reproduce " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 2 \
            else "seamless reproduce"
        if base or grids:
            command += f"   # called as run(..., base={base!r}, grids={grids!r})"
    write_json({"name": cfg.name, "description": cfg.description, "config": str(bench / "config.toml"),
                "command": command, "reference": None, "shift": 10.0, "target": 0.01}, bench / "run.json")
    tasks, todo = plan_run(cfg, ResultStore(bench))
    scenarios = sum(len(f.seeds) for f in cfg.instances)
    print(f"reproduce: {len(jobs)} runs of {len(args.experiments)} experiments, {scenarios} scenarios in "
          f"{len(cfg.instances)} families, {len(tasks)} tasks, {len(todo)} to run; rows in {bench / 'rows'}",
          file=sys.stderr)
    t0 = time.perf_counter()
    summary = run_bench(cfg, bench, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.no_progress)
    wall = time.perf_counter() - t0
    from benchmarks import paper

    results = summary.results
    run_df = paper.runs_frame(jobs, results, base)
    limits = paper.limits_frame(jobs, results, base)
    timings = paper.timings_frame(jobs, results, base, {t.key for t in todo}, wall)
    paper.write_outputs(out, run_df, limits, timings, command=command, figures=not args.no_figures,
                        experiments=args.experiments, base=base)
    print(f"reproduce: {summary.ran} tasks run now ({summary.failed} failed, {summary.timeouts} timed out), "
          f"{summary.skipped} from stored rows; wrote {out / 'README.md'}", file=sys.stderr)
    return run_df


def main(argv: Sequence[str] | None = None, *, base: dict[str, Any] | None = None,
         grids: dict[str, Sequence[Any]] | None = None):
    """``python -m benchmarks.reproduce [options]``: :func:`run` with the parsed options."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    command = " ".join(["seamless reproduce", *(shlex.quote(a) for a in argv)])
    if base or grids:
        command += f"   # called as main(..., base={base!r}, grids={grids!r})"
    return run(args, base=base, grids=grids, command=command)


if __name__ == "__main__":
    from seamless.errors import InputError

    try:
        main(sys.argv[1:])
    except InputError as exc:
        print(f"python -m benchmarks.reproduce: error: {exc}", file=sys.stderr)
        sys.exit(2)
