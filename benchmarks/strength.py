"""Formulation strength (issue 4, item 9): the plain big-M stage MILP against each strengthening.

Every configuration is a set of options of :func:`formulations.solve.solve_stage_milp`:

- ``plain``: J = 32, single-commodity flow, no valid cuts (no ``T_low``, no tour or hover
  cuts), no symmetry breaking, no tangent rounds, naive big-M (per-CP collector rows, the
  box's diagonal in every range row), no warm start;
- ``plain+X``: the plain model with one strengthening ``X`` switched on;
- ``default``: the options ``seamless solve`` runs (multi-commodity flow, hull collector,
  exact big-M, cuts with ``T_low`` and tour bounds, symmetry breaking, 10 tangent rounds,
  PMTP warm start);
- ``default+X`` and ``all``: the new cuts of this benchmark on top of the default.

For every (instance, mode, configuration) it runs the lower variant only (the upper
variant costs a second time limit and adds little: PMTP, CSTP and the refined lower-variant
plan give the upper bound), and records the LP relaxation bound of the same model, HiGHS's
final dual bound, the incumbent, nodes and wall time, and the certified sandwich of
MODEL.md section 8 (lower = max(T_low, dual bound) in region mode; upper = best verified
plan). Rows are appended to ``strength.csv`` as they finish; a rerun skips rows already
there, so runs can be extended. Every solve uses one thread; ``--workers`` (at most 2 on
this machine) run side by side. The load average is recorded at the start and end of
every solve.

Run: ``python -m benchmarks.strength --out results/strength --time-limit 120 --instances k8m3,k10m3``
then ``python -m benchmarks.strength --out results/strength --report``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import pandas as pd

PLAIN = dict(flow="single", cuts=False, symmetry=False, oa_rounds=0, big_m="naive", use_warm_start=False,
             use_tour_bounds=False, hover_conflict=False)
#: solve_stage_milp's defaults when this benchmark was run; hover_conflict became a default after it
DEFAULT: dict = dict(hover_conflict=False)

CONFIGS: dict[str, dict] = {
    "plain": PLAIN,
    "plain+multi": PLAIN | dict(flow="multi"),
    "plain+tight_big_m": PLAIN | dict(big_m="tight"),
    "plain+cuts": PLAIN | dict(cuts=True, use_tour_bounds=True),
    "plain+symmetry": PLAIN | dict(symmetry=True),
    "plain+oa": PLAIN | dict(oa_rounds=10),
    "plain+warm": PLAIN | dict(use_warm_start=True),
    "plain+hover_sync": PLAIN | dict(hover_sync=True),
    "plain+segment3": PLAIN | dict(segment_cuts=3),
    "default": DEFAULT,
    "default+hover_sync": DEFAULT | dict(hover_sync=True),
    "default+segment3": DEFAULT | dict(segment_cuts=3),
    "default+segment_all": DEFAULT | dict(segment_cuts=10_000),
    "all": DEFAULT | dict(hover_sync=True, segment_cuts=3),
    "all+segment_all": DEFAULT | dict(hover_sync=True, segment_cuts=10_000),
    "all+no_backhaul": DEFAULT | dict(hover_sync=True, segment_cuts=3, backhaul=False),
    "plain+conflicts": PLAIN | dict(conflicts=True),
    "default+conflicts": DEFAULT | dict(conflicts=True),
    "default+conflicts+hover_sync": DEFAULT | dict(conflicts=True, hover_sync=True),
    "all+conflicts": DEFAULT | dict(conflicts=True, hover_sync=True, segment_cuts=3),
    "plain+hover_conflict": PLAIN | dict(hover_conflict=True),
    "default+hover_conflict": DEFAULT | dict(hover_conflict=True),
    "default+conflicts+hover_conflict": DEFAULT | dict(conflicts=True, hover_conflict=True),
    "default+hover_conflict+joint_bounds": DEFAULT | dict(hover_conflict=True, joint_bounds=True),
    "plain+joint_bounds": PLAIN | dict(joint_bounds=True),
    # the same, HiGHS stopping at a relative gap of 0.4 % of its own (the certified gap is computed as always)
    "default+hover_conflict@gap0.4": DEFAULT | dict(hover_conflict=True, gap=0.004),
}

# name -> (K, M, seed)
INSTANCES = {f"k{k}m{m}s{s}": (k, m, s) for k in (6, 8, 10, 12) for m in (2, 3) for s in (0, 1)}


def _model_options(inst, mode: str, cfg: dict):
    """The :class:`MilpOptions` of the lower variant that ``solve_stage_milp`` would build."""
    from formulations.stage_milp import MilpOptions
    from heuristics.bound import lower_bound

    t_low = tours = None
    if mode == "region" and cfg.get("use_tour_bounds", True):
        lb = lower_bound(inst)
        t_low, tours = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
    keys = ("flow", "cuts", "symmetry", "big_m", "hover_sync", "segment_cuts", "backhaul", "conflicts", "hover_conflict", "joint_bounds")
    return MilpOptions(assignment=mode, stages=max(inst.num_cps, 1), t_low=t_low, tour_bounds=tours,
                       **{k: cfg[k] for k in keys if k in cfg})


def run_one(name: str, mode: str, config: str, time_limit: float) -> dict:
    from formulations.milp_solve import lp_relaxation_bound
    from formulations.solve import solve_stage_milp
    from seamless.generate import generate_instance

    k, m, s = INSTANCES[name]
    inst = generate_instance(k, m, s)
    cfg = CONFIGS[config]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    try:
        lp = lp_relaxation_bound(inst, _model_options(inst, mode, cfg), threads=1, time_limit=time_limit)
    except Exception as exc:  # noqa: BLE001 - reported in the row
        lp = None
        print(f"{name} {mode} {config}: LP failed: {exc}", flush=True)
    lp_s = time.perf_counter() - t0
    res = solve_stage_milp(inst, assignment=mode, time_limit=time_limit, threads=1, variants=("lower",),
                           **cfg)
    run = res.runs[0]
    row = dict(
        instance=name, K=k, M=m, seed=s, mode=mode, config=config, time_limit_s=time_limit,
        lp_bound=lp, lp_s=lp_s, milp_status=run.status, proven=run.proven_optimal,
        milp_bound=run.bound, incumbent=run.objective, milp_gap=run.gap, nodes=run.nodes, milp_wall_s=run.wall_s,
        t_low=res.t_low, lower=res.lower_bound, upper=res.upper_bound, cert_gap=res.gap, status=res.status,
        upper_from=res.plan_source, binaries=run.num_binaries, constraints=run.num_constraints,
        load_start=load0, load_end=os.getloadavg()[0], wall_s=time.perf_counter() - t0,
        timestamp_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    )
    return row


KEY = ["instance", "mode", "config", "time_limit_s"]


def _done(csv: Path) -> set[tuple]:
    if not csv.exists():
        return set()
    df = pd.read_csv(csv)
    return {(r.instance, r.mode, r.config, float(r.time_limit_s)) for r in df.itertuples()}


def _append(csv: Path, row: dict) -> None:
    df = pd.DataFrame([row])
    df.to_csv(csv, mode="a", header=not csv.exists(), index=False)


# -- report -----------------------------------------------------------------------------
def _f(x, nd=1):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _pct(x):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.2f}"


def table(df: pd.DataFrame) -> str:
    lines = ["| instance | mode | config | limit | time (s) | proven | LP bound | final bound | incumbent | MILP gap | "
             "T_low | cert. lower | upper | cert. gap | nodes | load |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    order = {c: i for i, c in enumerate(CONFIGS)}
    df = df.assign(_o=df.config.map(order)).sort_values(["mode", "M", "K", "seed", "time_limit_s", "_o"])
    for r in df.itertuples():
        lines.append(
            f"| {r.instance} | {r.mode} | {r.config} | {r.time_limit_s:.0f} | {r.milp_wall_s:.1f} | "
            f"{'yes' if r.proven else 'no'} | {_f(r.lp_bound)} | {_f(r.milp_bound)} | {_f(r.incumbent)} | "
            f"{_pct(r.milp_gap)} | {_f(r.t_low)} | {_f(r.lower)} | {_f(r.upper)} | {_pct(r.cert_gap)} | "
            f"{_f(r.nodes, 0)} | {r.load_start:.2f}-{r.load_end:.2f} |")
    return "\n".join(lines)


def largest_certified(df: pd.DataFrame, limit: float = 600, gap: float = 0.005) -> str:
    """Per mode and M: every instance run, whether some configuration certified it (gap <= 0.5 %)
    within ``limit`` s, the largest K with some seed certified and the largest with every seed run
    certified."""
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
                bad.append(f"{inst} ({_pct(gi.cert_gap.min())} %)")
        some = max(cert_by_k, default=None)
        every = max((K for K in cert_by_k if cert_by_k[K] == runs_by_k[K]), default=None)
        lines.append(f"| {mode} | {M} | {'; '.join(ok) or 'none'} | {'; '.join(bad) or 'none'} | "
                     f"{some if some is not None else 'none'} | {every if every is not None else 'none'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/strength")
    ap.add_argument("--time-limit", type=float, default=120)
    ap.add_argument("--instances", default="k8m3s0,k8m3s1", help="comma list of kKmMsS names")
    ap.add_argument("--modes", default="region", help="region,joint")
    ap.add_argument("--configs", default="plain,default", help=f"comma list of {', '.join(CONFIGS)}")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--report", action="store_true", help="print the tables of the CSV and exit")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    csv = out / "strength.csv"
    if a.report:
        df = pd.read_csv(csv)
        print(table(df))
        print()
        print(largest_certified(df))
        return
    done = _done(csv)
    jobs = [(n, mode, c, float(a.time_limit)) for n in a.instances.split(",") for mode in a.modes.split(",")
            for c in a.configs.split(",")]
    for n, _, c, _ in jobs:
        if n not in INSTANCES or c not in CONFIGS:
            raise SystemExit(f"unknown instance or config: {n} {c}")
    jobs = [j for j in jobs if j not in done]
    print(f"{len(jobs)} runs to do", flush=True)
    with ProcessPoolExecutor(max_workers=max(1, a.workers), max_tasks_per_child=1) as ex:
        futs = {ex.submit(run_one, *j): j for j in jobs}
        for f in as_completed(futs):
            try:
                row = f.result()
            except Exception as exc:  # noqa: BLE001
                print(f"{futs[f]} failed: {exc!r}", flush=True)
                continue
            _append(csv, row)
            print(f"{row['instance']} {row['mode']} {row['config']}: bound {_f(row['milp_bound'])} "
                  f"inc {_f(row['incumbent'])} lower {_f(row['lower'])} upper {_f(row['upper'])} "
                  f"gap {_pct(row['cert_gap'])} % in {row['milp_wall_s']:.1f} s", flush=True)


if __name__ == "__main__":
    main()
