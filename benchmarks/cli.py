"""The subcommands of the benchmarks: ``seamless reproduce`` (:mod:`benchmarks.reproduce`), ``seamless bench``
and ``seamless bench-report``."""

from __future__ import annotations

import argparse

from seamless.cli import EXIT_OK, register


def _add(p: argparse.ArgumentParser) -> None:
    from benchmarks.reproduce import add_arguments

    add_arguments(p)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.reproduce import finish_args, run

    run(finish_args(args))
    return EXIT_OK


register("reproduce", "reproduce the paper's simulation (section IV) through the benchmark runner: "
                      "runs, comparison report and figures in --out (default out/reproduction)", _add, _run)


# -- seamless bench -----------------------------------------------------------------------------
def _add_bench(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="benchmark config (TOML or YAML), e.g. benchmarks/configs/default.toml")
    p.add_argument("--out", help="results folder (default out/bench/NAME; the committed results are "
                                 "results/bench/NAME: give that to update them)")
    p.add_argument("--workers", type=int, default=2, help="workers of the local Dask cluster (default 2)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler to use instead of a local cluster")
    p.add_argument("--rerun-failed", action="store_true", help="redo tasks whose stored row failed")
    p.add_argument("--no-report", action="store_true", help="run only; make the report later with bench-report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run_bench(args: argparse.Namespace) -> int:
    import shlex
    import sys
    from pathlib import Path

    from benchmarks.config import load_config
    from benchmarks.runner import run_bench
    from seamless.errors import InputError

    cfg = load_config(args.config)
    if args.workers < 1:
        raise InputError("--workers", args.workers, "at least one worker is needed")
    out = Path(args.out) if args.out else Path("out/bench") / cfg.name
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "is a file, not a folder")
    from seamless.jsonio import json_text
    from seamless.outputs import check_output, write_output

    check_output(out / "run.json", "--out")  # nothing is made until the run starts
    command = "seamless bench " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 2 \
        else f"seamless bench {args.config}"
    meta = {"name": cfg.name, "description": cfg.description, "config": str(args.config), "command": command,
            "reference": cfg.report.reference, "shift": cfg.report.shift, "target": cfg.report.target}

    def start() -> None:  # the cluster answers: now the folder is made
        write_output(out / "run.json", json_text(meta), "--out")
        print(f"{cfg.name}: results go to {out}" + ("" if args.out else f" (the default; --out results/bench/"
              f"{cfg.name} updates the committed results)"), file=sys.stderr, flush=True)

    s = run_bench(cfg, out, workers=args.workers, scheduler=args.scheduler, rerun_failed=args.rerun_failed,
                  progress=not args.no_progress, on_start=start)
    print(f"{cfg.name}: {s.total} tasks, {s.skipped} already done, {s.ran} run now "
          f"({s.failed} failed, {s.timeouts} timed out); results in {out}")
    if not args.no_report:
        path = _report(out)
        print(f"report: {path}")
    return EXIT_OK


def _report(out) -> object:
    from pathlib import Path

    from benchmarks.report import write_report
    from seamless.errors import InputError
    from seamless.jsonio import mapping, read_json

    if not out.is_dir():
        raise InputError("out", str(out), "no such results folder")
    if not (out / "run.json").is_file():
        raise InputError("out", str(out), "not a results folder of seamless bench (no run.json)")
    meta = mapping(read_json(out / "run.json"), "run.json")
    for key in ("name", "description", "command", "reference", "shift", "target"):
        if key not in meta:
            raise InputError(f"run.json.{key}", None, f"required field is missing in {out / 'run.json'}")
    config = meta.get("config")
    if isinstance(config, str) and Path(config).is_file() and any((out / "rows").glob("*.parquet")):
        # the rows of the config's tasks, as the runner exports them at its end (a run stopped early or
        # resumed since has rows its results.parquet lacks)
        from benchmarks.config import load_config
        from benchmarks.store import ResultStore
        from benchmarks.tasks import expand

        ResultStore(out).export([t.key for t in expand(load_config(config))])
    return write_report(out, name=meta["name"], description=meta["description"], command=meta["command"],
                        reference=meta["reference"], shift=meta["shift"], target=meta["target"])


def _add_bench_report(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="results folder of a seamless bench run")


def _run_bench_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    print(f"report: {_report(Path(args.out))}")
    return EXIT_OK


register("bench", "run a benchmark config on Dask (resumable) and report it", _add_bench, _run_bench)
register("bench-report", "write the report of a benchmark results folder", _add_bench_report, _run_bench_report)
