"""Speed of the whole pipeline: scenario, clustering, regions, PMTP, verification.

Targets (issue 3): under 2 s on the paper scenario (1000 SNs, 8 km square) and
under 60 s at 10,000 SNs on a square 25 km wide (about the same density), on
the 2-core machine. Each case is run several times in one process; medians
are quoted, with a cProfile of one run to show where the time goes.

Run: ``python -m benchmarks.speed --out results`` (add ``--quick`` for one run
per case).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time
from pathlib import Path

import pandas as pd

from benchmarks.environment import environment_markdown
from heuristics.pmtp import plan_pmtp
from seamless.build import build_instance
from seamless.scenario import ScenarioParams, generate_scenario
from seamless.verify import verify

CASES = {
    "paper-1000": dict(area_x=8000.0, area_y=8000.0, num_sns=1000),
    "large-10000": dict(area_x=25000.0, area_y=25000.0, num_sns=10000),
}
TARGET_S = {"paper-1000": 2.0, "large-10000": 60.0}


def run_once(params: ScenarioParams, seed: int) -> dict:
    t0 = time.perf_counter()
    scenario = generate_scenario(params, seed)
    t1 = time.perf_counter()
    built = build_instance(scenario)
    t2 = time.perf_counter()
    stage_plan, info = plan_pmtp(built.instance)
    t3 = time.perf_counter()
    report = verify(built.instance, stage_plan)
    t4 = time.perf_counter()
    return {
        "num_cps": built.instance.num_cps,
        "num_uavs": built.instance.num_uavs,
        "clustering_rounds": built.clustering.num_rounds,
        "feasible": report.feasible,
        "completion_time": report.completion_time,
        "scenario_s": t1 - t0,
        "cluster_regions_s": t2 - t1,
        "pmtp_s": t3 - t2,
        "verify_s": t4 - t3,
        "total_s": t4 - t0,
    }


def profile_once(params: ScenarioParams, seed: int, top: int = 12) -> str:
    prof = cProfile.Profile()
    prof.enable()
    run_once(params, seed)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(top)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
    return "\n".join(lines[start:])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--runs", type=int, default=5, help="runs per case at 1000 SNs")
    ap.add_argument("--large-runs", type=int, default=3, help="runs per case at 10,000 SNs")
    ap.add_argument("--quick", action="store_true", help="one run per case")
    args = ap.parse_args(argv)
    rows = []
    profiles = {}
    for case, kw in CASES.items():
        for n_init in (10, 1):
            params = ScenarioParams(**kw, kmeans_n_init=n_init)
            runs = 1 if args.quick else (args.runs if case.startswith("paper") else args.large_runs)
            for r in range(runs):
                row = run_once(params, seed=r)
                row.update(case=case, kmeans_n_init=n_init, seed=r)
                rows.append(row)
                print(case, n_init, r, f"{row['total_s']:.2f} s", flush=True)
            profiles[(case, n_init)] = profile_once(params, seed=0)
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "speed.csv", index=False)
    cols = ["scenario_s", "cluster_regions_s", "pmtp_s", "verify_s", "total_s"]
    med = df.groupby(["case", "kmeans_n_init"])[cols + ["num_cps", "num_uavs", "clustering_rounds"]].median()
    lines = [
        "# Pipeline speed",
        "",
        "Command: `python -m benchmarks.speed --out results`. Whole pipeline: scenario, clustering and "
        "regions (Algorithm 1, eqs. 17-18), PMTP, verification; seeds 0, 1, ... one per run, in one process. "
        "Medians of the runs (seconds).",
        "",
        "| case | k-means restarts | runs | scenario | clustering + regions | PMTP | verify | total | target | met | K | M | K values tried |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for (case, n_init), m in med.iterrows():
        runs = int(((df.case == case) & (df.kmeans_n_init == n_init)).sum())
        lines.append(
            f"| {case} | {n_init} | {runs} | {m.scenario_s:.3f} | {m.cluster_regions_s:.3f} | {m.pmtp_s:.3f} | "
            f"{m.verify_s:.3f} | {m.total_s:.3f} | {TARGET_S[case]:.0f} | {'yes' if m.total_s < TARGET_S[case] else 'no'} | "
            f"{m.num_cps:.0f} | {m.num_uavs:.0f} | {m.clustering_rounds:.0f} |"
        )
    lines += ["", "Every plan passed the verifier: " + ("yes" if df.feasible.all() else "NO"), ""]
    lines += ["## Where the time goes (cProfile of seed 0, cumulative)", ""]
    for (case, n_init), text in profiles.items():
        lines += [f"### {case}, {n_init} k-means restarts", "", "```", text, "```", ""]
    lines += ["## Machine", "", environment_markdown(), ""]
    (args.out / "speed.md").write_text("\n".join(lines))
    print((args.out / "speed.md").read_text())


if __name__ == "__main__":
    main()
