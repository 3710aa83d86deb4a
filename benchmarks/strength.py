"""Formulation strength through the runner: ``benchmarks/configs/strength.toml`` and its tables.

The config runs the stage MILP's lower variant (``variants = ["lower"]``, its
solve given the whole task limit, one thread) on generated instances, with
the plain big-M model and each strengthening as one label ``MODE/CONFIG``
each (``results/strength/README.md`` says what every configuration is). This
module runs it, or a part of it (``--families``), with
:func:`benchmarks.runner.run_bench` into ``OUT/bench/``, and makes its tables
from the runner's rows only:

- :func:`strength_frame`: one row per task with what the strength tables
  show: HiGHS's root bound (``MilpRun.root_bound``: its dual bound when the
  search left the root node), its final bound, the incumbent, nodes and time
  of the lower variant's solve, and the certified sandwich of the task
  (lower = max(T_low, dual bound) in region mode, upper = best verified plan);
- :func:`table`, :func:`largest_certified`, :func:`search_moves`: the tables of
  ``OUT/report.md``.

Run: ``python -m benchmarks.strength --out results/strength`` (every task: at
its limits 2.4 hours of one core), or ``... --families k8m2s0,k8m3s0`` for a
part; ``--report-only`` remakes the report from the stored rows. Task keys do
not depend on ``--families``, so a part run into the same folder is reused by
a fuller one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import pandas as pd

from benchmarks.report import fmt, md_table

__all__ = ["CONFIG", "strength_frame", "table", "largest_certified", "search_moves", "write_report", "main"]

CONFIG = Path(__file__).resolve().parent / "configs" / "strength.toml"


def _lower_run(extra: dict) -> dict:
    runs = [r for r in extra.get("runs", []) if r.get("variant") == "lower"]
    return runs[0] if runs else {}


def strength_frame(results: pd.DataFrame) -> pd.DataFrame:
    """One row per stage-MILP task of a strength run (module docstring)."""
    rows = []
    for r in results.to_dict("records"):
        if r["method"] != "stage-milp":
            continue
        extra = json.loads(r["extra"]) if isinstance(r.get("extra"), str) else {}
        run = _lower_run(extra)
        mode, _, config = str(r["label"]).partition("/")
        rows.append({
            "instance": r["family"], "K": r["K"], "M": r["M"], "seed": r["instance_seed"], "mode": mode,
            "config": config, "time_limit_s": r["time_limit_s"], "milp_status": run.get("status"),
            "proven": run.get("proven_optimal"), "root_bound": run.get("root_bound"), "milp_bound": run.get("bound"),
            "incumbent": run.get("objective"), "milp_gap": run.get("gap"), "nodes": run.get("nodes"),
            "milp_wall_s": run.get("wall_s"), "t_low": extra.get("t_low"), "lower": r["lower_bound"],
            "upper": r["upper_bound"], "cert_gap": r["gap"], "status": extra.get("status", r["solver_status"]),
            "upper_from": extra.get("plan_source"), "binaries": run.get("num_binaries"),
            "constraints": run.get("num_constraints"), "task_status": r["status"], "load_end": r["load_1m"],
            "task_wall_s": r["task_wall_s"], "finished_utc": r["finished_utc"], "commit": r.get("env_commit"),
            "key": r["key"],
        })
    df = pd.DataFrame(rows)
    for c in ("root_bound", "milp_bound", "incumbent", "milp_gap", "milp_wall_s", "t_low", "lower", "upper",
              "cert_gap", "nodes", "load_end"):
        if c in df:
            df[c] = pd.to_numeric(df[c], errors="coerce")
    return df


def _order(df: pd.DataFrame) -> pd.DataFrame:
    return df.sort_values(["mode", "M", "K", "seed", "time_limit_s", "config"]).reset_index(drop=True)


def table(df: pd.DataFrame) -> list[str]:
    """Every run: time, proven, root and final bound, incumbent, MILP gap, T_low, certified sandwich, nodes."""
    d = _order(df).assign(proven_=lambda x: x["proven"].map({True: "yes", False: "no"}))
    return md_table(d, [("instance", "instance", None), ("mode", "mode", None), ("config", "config", None),
                        ("time_limit_s", "limit", 0), ("milp_wall_s", "time (s)", 1), ("proven_", "proven", None),
                        ("root_bound", "root bound", 1), ("milp_bound", "final bound", 1),
                        ("incumbent", "incumbent", 1), ("milp_gap", "MILP gap", 2, True), ("t_low", "T_low", 1),
                        ("lower", "cert. lower", 1), ("upper", "upper", 1), ("cert_gap", "cert. gap", 2, True),
                        ("nodes", "nodes", 0), ("load_end", "load at end", 2)])


def largest_certified(df: pd.DataFrame, limit: float = 600, gap: float = 0.005) -> list[str]:
    """Per mode and M: which instances some configuration certified (gap <= ``gap``) within ``limit`` s."""
    lines = ["| mode | M | certified (by config, time) | not certified (best cert. gap) | largest K, some seed | "
             "largest K, every seed run |", "| --- | --- | --- | --- | --- | --- |"]
    d = df[df.time_limit_s <= limit]
    for (mode, M), g in d.groupby(["mode", "M"]):
        ok, bad, cert_by_k, runs_by_k = [], [], {}, {}
        for inst, gi in g.groupby("instance"):
            K = int(gi.K.iloc[0])
            runs_by_k.setdefault(K, set()).add(inst)
            good = gi[gi.cert_gap <= gap]
            if len(good):
                r = good.sort_values("milp_wall_s").iloc[0]
                ok.append(f"{inst} ({r.config}, {r.milp_wall_s:.0f} s)")
                cert_by_k.setdefault(K, set()).add(inst)
            else:
                bad.append(f"{inst} ({fmt(gi.cert_gap.min(), 2, True)})")
        some = max(cert_by_k, default=None)
        every = max((K for K in cert_by_k if cert_by_k[K] == runs_by_k[K]), default=None)
        lines.append(f"| {mode} | {M} | {'; '.join(ok) or 'none'} | {'; '.join(bad) or 'none'} | "
                     f"{some if some is not None else 'none'} | {every if every is not None else 'none'} |")
    return lines


def search_moves(df: pd.DataFrame, rel: float = 1e-6) -> pd.DataFrame:
    """The runs whose final dual bound is above the root bound (by more than ``rel``, relative): what the
    branch-and-bound search added beyond the root."""
    d = df[df["root_bound"].notna() & df["milp_bound"].notna()]
    moved = d["milp_bound"] > d["root_bound"] + rel * d["milp_bound"].abs().clip(lower=1.0)
    return _order(d[moved])


def write_report(out: Path, df: pd.DataFrame, command: str) -> Path:
    """``OUT/report.md`` and ``OUT/strength_runner.csv`` from the rows of a strength run."""
    df = _order(df)
    df.to_csv(out / "strength_runner.csv", index=False)
    moved = search_moves(df)
    no_root = df[df["root_bound"].isna()]
    L = ["# Formulation strength through the runner", "", "Made by", "", "```bash", command, "```", "",
         f"{len(df)} tasks of `benchmarks/configs/strength.toml` (rows in `bench/`, flattened in "
         "`strength_runner.csv`). Times in seconds. `root bound`: HiGHS's dual bound when its search left the root "
         "node (after presolve, root cuts and restarts; for a solve that never left the root, its final bound); "
         "`final bound`: its dual bound at the end; both of the lower variant (with tangent rounds, the best "
         "round's). `cert. lower` = max(T_low, final bound) in region mode. `load at end`: the 1-minute load "
         "average when the task finished.", ""]
    L += table(df) + [""]
    L += [f"The search moved the bound beyond the root in {len(moved)} of {len(df) - len(no_root)} runs"
          + (":" if len(moved) else "."), ""]
    if len(moved):
        L += md_table(moved.assign(gain=moved.milp_bound - moved.root_bound),
                      [("instance", "instance", None), ("mode", "mode", None), ("config", "config", None),
                       ("root_bound", "root bound", 1), ("milp_bound", "final bound", 1), ("gain", "gain", 1),
                       ("nodes", "nodes", 0)]) + [""]
    if len(no_root):
        L += [f"No root bound was recorded in {len(no_root)} runs (HiGHS reported no finite bound before the "
              "search, or the task was killed).", ""]
    L += ["By mode and M (certified: gap <= 0.5 % within 600 s):", ""] + largest_certified(df) + [""]
    commits = sorted(str(c) for c in df["commit"].dropna().unique())
    L += [f"Code: commit {', '.join(commits) or 'unknown'}. Rows finished between {df.finished_utc.min()} and "
          f"{df.finished_utc.max()} (UTC).", ""]
    path = out / "report.md"
    path.write_text("\n".join(L))
    return path


def _part(cfg, families: list[str]):
    """The config restricted to ``families`` (the task keys do not change)."""
    from seamless.errors import InputError

    known = [f.family for f in cfg.instances]
    for f in families:
        if f not in known:
            raise InputError("--families", f, f"not a family of {CONFIG.name}; families: {', '.join(known)}")
    methods = []
    for m in cfg.methods:
        fams = tuple(f for f in (m.families or known) if f in families)
        if fams:
            methods.append(dataclasses.replace(m, families=fams))
    return dataclasses.replace(cfg, instances=tuple(f for f in cfg.instances if f.family in families),
                               methods=tuple(methods))


def main(argv: list[str] | None = None) -> int:
    import shlex

    from benchmarks.config import load_config
    from benchmarks.report import load_results
    from benchmarks.runner import run_bench
    from seamless.errors import InputError

    ap = argparse.ArgumentParser(prog="python -m benchmarks.strength", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/strength"),
                    help="results folder (default out/strength; results/strength updates the committed one)")
    ap.add_argument("--families", help="comma-separated families of the config to run (default all)")
    ap.add_argument("--workers", type=int, default=2, help="workers of the local Dask cluster (default 2)")
    ap.add_argument("--report-only", action="store_true", help="remake the report from the stored rows")
    ap.add_argument("--no-progress", action="store_true")
    argv = sys.argv[1:] if argv is None else argv
    args = ap.parse_args(argv)
    bench = args.out / "bench"
    try:
        cfg = load_config(CONFIG)
        if args.families:
            cfg = _part(cfg, [f.strip() for f in args.families.split(",") if f.strip()])
        if args.workers < 1:
            raise InputError("--workers", args.workers, "at least one worker is needed")
        bench.mkdir(parents=True, exist_ok=True)
        command = " ".join(["python -m benchmarks.strength", *(shlex.quote(a) for a in argv)])
        if not args.report_only:  # so that seamless bench-report OUT/bench works too
            from seamless.jsonio import write_json

            write_json({"name": cfg.name, "description": cfg.description,
                        "config": str(CONFIG.relative_to(CONFIG.parents[2])),
                        "command": command, "reference": None, "shift": 10.0, "target": 0.01}, bench / "run.json")
        if args.report_only:
            df = load_results(bench)
        else:
            df = run_bench(cfg, bench, workers=args.workers, progress=not args.no_progress).results
    except InputError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"report: {write_report(args.out, strength_frame(df), command)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
