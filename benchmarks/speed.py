"""Speed of the whole pipeline: scenario, clustering, regions, PMTP, verification.

Targets (issue 3): under 2 s on the paper scenario (1000 SNs, 8 km square) and
under 60 s at 10,000 SNs on a square 25 km wide (about the same density), on
the 2-core machine, with the default settings (``ScenarioParams`` defaults:
``clustering="kmeans"``, ten k-means++ restarts per K; ``cluster_sns``'s
default K search, ``search="auto"``). Every run is recorded with the load
average before and after it; medians are quoted, with a cProfile of one run.

At 10,000 SNs the first ``--old-runs`` seeds are also run with Algorithm 1's
one-by-one K search (``search="sequential"``, the code before the fast
search), each right after the fast run of the same seed, so that the two are
compared on one machine state (ratios) and their K and clusters can be set
side by side. The paper-scale instances are checked against
``tests/data/clustering_reference.json`` (Algorithm 1 as it was before the
fast search): 1000 SNs, seeds 0-19, :data:`REFERENCE_CONFIGS`.

Run: ``nice -n 10 python -m benchmarks.speed --out results`` (``--quick``:
one run per case, no old runs, no reference check; ``--report-from CSV``: no
timed runs, the report rebuilt from a CSV of earlier runs).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import functools
import hashlib
import io
import json
import os
import pstats
import sys
import time
from pathlib import Path
from unittest import mock

import numpy as np
import pandas as pd

import seamless.build
from benchmarks.environment import environment_markdown
from heuristics.pmtp import plan_pmtp
from seamless.build import build_instance
from seamless.channel import r_g2u
from seamless.clustering import SEQUENTIAL_WORK, Clustering, cluster_sns
from seamless.scenario import ScenarioParams, generate_scenario
from seamless.verify import verify

CASES = {
    "paper-1000": dict(area_x=8000.0, area_y=8000.0, num_sns=1000),
    "large-10000": dict(area_x=25000.0, area_y=25000.0, num_sns=10000),
}
TARGET_S = {"paper-1000": 2.0, "large-10000": 60.0}

#: The paper-scale parameter sets whose clusters must not change (1000 SNs, seeds 0-19).
REFERENCE_CONFIGS = {
    "kmeans": ScenarioParams(),
    "balanced": ScenarioParams(clustering="balanced"),
    "kmeans-beta-38.5": dataclasses.replace(ScenarioParams(), beta_0_db=-38.5),
    "balanced-beta-38.5": dataclasses.replace(ScenarioParams(), beta_0_db=-38.5, clustering="balanced"),
}
REFERENCE_PATH = Path(__file__).resolve().parents[1] / "tests" / "data" / "clustering_reference.json"


def fingerprint(c: Clustering) -> dict:
    """K, K values tried, d_max (exact, as float.hex), n_max and SHA-256 of labels and centroids."""
    return {
        "K": int(c.k),
        "num_rounds": int(c.num_rounds),
        "d_max": float(c.d_max).hex(),
        "n_max": int(c.n_max),
        "labels_sha256": hashlib.sha256(np.ascontiguousarray(c.labels, dtype="<i8").tobytes()).hexdigest(),
        "centroids_sha256": hashlib.sha256(np.ascontiguousarray(c.centroids, dtype="<f8").tobytes()).hexdigest(),
    }


def load_reference(path: Path = REFERENCE_PATH) -> dict:
    return json.loads(path.read_text())


def check_reference(ref: dict, seeds: range = range(20), configs: dict | None = None) -> pd.DataFrame:
    """Algorithm 1 (``cluster_sns`` defaults) now against the stored reference, per scenario.

    Also records the K that the search would return with no one-by-one phase
    (``sequential_work=0``: doubling steps and bisection from the first K),
    to show what the phase is for.
    """
    rows = []
    for name, p in (configs or REFERENCE_CONFIGS).items():
        r = r_g2u(p)
        for seed in seeds:
            want = ref["paper"][f"{name}/s{seed}"]
            scenario = generate_scenario(p, seed)
            c = cluster_sns(scenario, r)
            got = fingerprint(c)
            rows.append({"config": name, "seed": seed, "K_ref": want["K"], "K_now": got["K"],
                         "every_k_tried": c.every_k_tried, "identical": got == want,
                         "differs_in": ",".join(k for k in want if want[k] != got[k]),
                         "K_no_sequential_phase": cluster_sns(scenario, r, sequential_work=0).k})
    return pd.DataFrame(rows)


def _load() -> float:
    return os.getloadavg()[0]


def run_once(params: ScenarioParams, seed: int, search: str = "auto") -> dict:
    """One pipeline run; ``search`` is passed to ``cluster_sns`` inside ``build_instance``."""
    load_before = _load()
    clusterer = functools.partial(cluster_sns, search=search)
    with mock.patch.object(seamless.build, "cluster_sns", clusterer):
        c0 = time.process_time()
        t0 = time.perf_counter()
        scenario = generate_scenario(params, seed)
        t1 = time.perf_counter()
        built = build_instance(scenario)
        t2 = time.perf_counter()
        c2 = time.process_time()
        stage_plan, _ = plan_pmtp(built.instance)
        t3 = time.perf_counter()
        report = verify(built.instance, stage_plan)
        t4 = time.perf_counter()
        c4 = time.process_time()
    cl = built.clustering
    fp = fingerprint(cl)
    return {
        "search": search,
        "num_cps": built.instance.num_cps,
        "num_uavs": built.instance.num_uavs,
        "clustering_rounds": cl.num_rounds,
        "every_k_tried": cl.every_k_tried,
        "k_tried": " ".join(map(str, cl.k_tried)),
        "feasible": report.feasible,
        "completion_time": report.completion_time,
        "scenario_s": t1 - t0,
        "cluster_regions_s": t2 - t1,
        "pmtp_s": t3 - t2,
        "verify_s": t4 - t3,
        "total_s": t4 - t0,
        "cluster_cpu_s": c2 - c0,
        "total_cpu_s": c4 - c0,
        "load_before": load_before,
        "load_after": _load(),
        "labels_sha256": fp["labels_sha256"],
        "centroids_sha256": fp["centroids_sha256"],
    }


def profile_once(params: ScenarioParams, seed: int, top: int = 12) -> str:
    prof = cProfile.Profile()
    prof.enable()
    run_once(params, seed)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(top)
    lines = [_relative(ln) for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
    return "\n".join(lines[start:])


def _relative(line: str) -> str:
    """A profile line with this machine's paths cut: the repository's files relative to it, installed
    packages from their ``site-packages`` folder on."""
    import re

    root = str(Path(__file__).resolve().parents[1]) + "/"
    line = line.replace(root, "")
    return re.sub(r"\S*/site-packages/", "site-packages/", line)


def _row(case: str, n_init: int, seed: int, search: str) -> dict:
    params = ScenarioParams(**CASES[case], kmeans_n_init=n_init)
    row = run_once(params, seed, search)
    row.update(case=case, kmeans_n_init=n_init, seed=seed)
    print(f"{case} n_init={n_init} seed={seed} {search}: {row['total_s']:.2f} s, K = {row['num_cps']}, "
          f"{row['clustering_rounds']} K tried, load {row['load_before']:.2f} -> {row['load_after']:.2f}",
          flush=True)
    return row


def _verdict(df: pd.DataFrame) -> list[str]:
    """The target lines, from the default-settings runs alone."""
    out = []
    for case in CASES:
        d = df[(df.case == case) & (df.kmeans_n_init == 10) & (df.search == "auto")]
        if d.empty:
            continue
        med, target = d.total_s.median(), TARGET_S[case]
        over = int((d.total_s >= target).sum())
        out.append(
            f"- **{case}, default settings: {'met' if med < target else 'missed'}**: median wall time "
            f"{med:.1f} s over {len(d)} runs against {target:.0f} s (fastest {d.total_s.min():.1f} s, "
            f"slowest {d.total_s.max():.1f} s; {over} of {len(d)} runs at or over the target; "
            f"1-min load {d.load_before.min():.2f}-{d.load_after.max():.2f} on {os.cpu_count()} cores). "
            f"CPU time of the process: median {d.total_cpu_s.median():.1f} s "
            f"({d.total_cpu_s.min():.1f}-{d.total_cpu_s.max():.1f} s, under the target in "
            f"{int((d.total_cpu_s < target).sum())} of {len(d)} runs); the process had a median "
            f"{(d.total_cpu_s / d.total_s).median():.0%} of a core (CPU / wall time)."
        )
    return out


def _report(df: pd.DataFrame, ref_df: pd.DataFrame | None, ref: dict, profiles: dict, argv: list[str],
            runs_from: Path | None = None) -> str:
    cmd = "nice -n 10 python -m benchmarks.speed " + " ".join(argv)
    if runs_from is None:
        made = f"Command: `{cmd.strip()}` (one process; seeds 0, 1, ... one per run)."
    else:
        made = (f"Runs read from `{runs_from}`, made by `nice -n 10 python -m benchmarks.speed --out "
                f"{runs_from.parent}` (one process; seeds 0, 1, ... one per run); this page rebuilt from them "
                f"by `{cmd.strip()}`, which re-runs only the reference check and the profiles.")
    L = [
        "# Pipeline speed",
        "",
        f"{made} Whole pipeline: scenario, "
        "clustering and regions (Algorithm 1, eqs. 17-18), PMTP, verification. Times in seconds; the load is "
        "the 1-minute load average just before and just after each run (2 cores, shared with other users).",
        "",
        "## Verdict",
        "",
        *_verdict(df),
        "",
    ]
    large = df[(df.case == "large-10000") & (df.kmeans_n_init == 10)]
    pairs = large.pivot_table(index="seed", columns="search", values="total_s")
    if "sequential" in pairs and "auto" in pairs:
        pairs = pairs.dropna()
        ratios = pairs["sequential"] / pairs["auto"]
        cpu = large.pivot_table(index="seed", columns="search", values="total_cpu_s").loc[pairs.index]
        cpu_ratios = cpu["sequential"] / cpu["auto"]
        L += [f"- Same-run comparison at 10,000 SNs (default settings), Algorithm 1's one-by-one K search "
              f"(`search=\"sequential\"`, the code before this change) against the new default search, seeds "
              f"{', '.join(map(str, pairs.index))}, each pair run back to back: old / new pipeline time "
              f"{', '.join(f'{r:.1f}x' for r in ratios)} (wall), {', '.join(f'{r:.1f}x' for r in cpu_ratios)} "
              f"(CPU); the old search took {', '.join(f'{t:.0f}' for t in pairs['sequential'])} s wall, "
              f"{', '.join(f'{t:.0f}' for t in cpu['sequential'])} s CPU.", ""]
    L += ["## All runs", "",
          "| case | restarts | K search | seed | load before | load after | scenario | clustering + regions | "
          "PMTP | verify | total | CPU total | K | M | K values tried | every K below tried | verified |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in df.itertuples():
        L.append(f"| {r.case} | {r.kmeans_n_init} | {r.search} | {r.seed} | {r.load_before:.2f} | "
                 f"{r.load_after:.2f} | {r.scenario_s:.3f} | {r.cluster_regions_s:.2f} | {r.pmtp_s:.2f} | "
                 f"{r.verify_s:.2f} | **{r.total_s:.2f}** | {r.total_cpu_s:.2f} | {r.num_cps} | {r.num_uavs} | "
                 f"{r.clustering_rounds} | {'yes' if r.every_k_tried else 'no'} | {'yes' if r.feasible else 'NO'} |")
    L += ["", "## Medians", "",
          "| case | restarts | K search | runs | clustering + regions | PMTP | verify | total | CPU total | "
          "target | met (wall) |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (case, n_init, search), g in df.groupby(["case", "kmeans_n_init", "search"], sort=False):
        med = g.total_s.median()
        L.append(f"| {case} | {n_init} | {search} | {len(g)} | {g.cluster_regions_s.median():.2f} | "
                 f"{g.pmtp_s.median():.2f} | {g.verify_s.median():.2f} | {med:.2f} | {g.total_cpu_s.median():.2f} | "
                 f"{TARGET_S[case]:.0f} | {'yes' if med < TARGET_S[case] else 'no'} |")
    L += ["", "Every plan passed the verifier: " + ("yes" if df.feasible.all() else "**NO**"), ""]

    L += ["## K and clusters at 10,000 SNs against Algorithm 1", "",
          f"The default search tries K one by one (Algorithm 1) while the work, the sum of N * K over the K "
          f"tried, is below {SEQUENTIAL_WORK:.0e}; at 10,000 SNs that is about six values of K. Then it "
          "takes doubling steps to a K that passes and bisects between the last failing and that K. The "
          "result passes both limits and K - 1 fails, but Algorithm 1 returns the *first* K that passes, "
          "and the test is not monotone in K (a K that passes is often followed by several that fail), so "
          "the K found can be larger than Algorithm 1's. The clusters at any K tried are exactly "
          "Algorithm 1's at that K (same clusterer, same seed).", "",
          "| seed | Algorithm 1: K | K values tried | new search: K | K values tried | same K | same clusters | "
          "source of Algorithm 1's K |",
          "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    new = large[large.search == "auto"].drop_duplicates("seed").set_index("seed")
    old = large[large.search == "sequential"].drop_duplicates("seed").set_index("seed")
    for seed, n in new.iterrows():
        if seed in old.index:
            o, src = old.loc[seed], "this run"
            ok, ol, oc, orr = o.num_cps, o.labels_sha256, o.centroids_sha256, o.clustering_rounds
        elif f"kmeans/s{seed}" in ref.get("large_10000", {}):
            o, src = ref["large_10000"][f"kmeans/s{seed}"], "reference file"
            ok, ol, oc, orr = o["K"], o["labels_sha256"], o["centroids_sha256"], o["num_rounds"]
        else:
            continue
        same = ol == n.labels_sha256 and oc == n.centroids_sha256
        L.append(f"| {seed} | {ok} | {orr} | {n.num_cps} | {n.clustering_rounds} | "
                 f"{'yes' if ok == n.num_cps else 'no'} | {'yes' if same else 'no'} | {src} |")
    if not old.empty:
        for seed, o in old.iterrows():
            want = ref.get("large_10000", {}).get(f"kmeans/s{seed}")
            if want is not None:
                agree = (want["K"] == o.num_cps and want["labels_sha256"] == o.labels_sha256
                         and want["centroids_sha256"] == o.centroids_sha256)
                L.append(f"\nSequential search, seed {seed}, against the reference file made before the change: "
                         f"{'identical' if agree else '**differs**'}.")
    L.append("")

    if ref_df is not None:
        n_ok = int(ref_df.identical.sum())
        L += ["## Paper-scale instances against the reference", "",
              f"`tests/data/clustering_reference.json` holds K, the K values tried, d_max, n_max and SHA-256 "
              f"hashes of the labels and centroids that Algorithm 1 gave before the fast search "
              f"(commit {ref['made_with']['commit'][:7]}), on 1000 SNs at seeds 0-19 for "
              f"{', '.join(f'`{k}`' for k in REFERENCE_CONFIGS)}. Now: **{n_ok} of {len(ref_df)} identical** "
              f"(bit for bit); every one stopped within the one-by-one phase: "
              f"{'yes' if ref_df.every_k_tried.all() else 'NO'}.", "",
              f"Without the one-by-one phase (`sequential_work=0`: doubling steps and bisection from the "
              f"first K) {int((ref_df.K_no_sequential_phase != ref_df.K_ref).sum())} of {len(ref_df)} of these "
              f"scenarios would get another K (always a larger one: "
              f"{int((ref_df.K_no_sequential_phase > ref_df.K_ref).sum())}), which is why the default search "
              "tries K one by one as long as that is cheap.", ""]
        bad = ref_df[~ref_df.identical]
        for r in bad.itertuples():
            L.append(f"- {r.config} seed {r.seed}: K {r.K_ref} -> {r.K_now}, differs in {r.differs_in}")
        L.append("")

    L += ["## Where the time goes (cProfile of seed 0, default search, cumulative)", ""]
    for (case, n_init), text in profiles.items():
        L += [f"### {case}, {n_init} k-means restarts", "", "```", text, "```", ""]
    L += ["## Machine", "", environment_markdown(), ""]
    return "\n".join(L)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--runs", type=int, default=5, help="runs per case at 1000 SNs")
    ap.add_argument("--large-runs", type=int, default=7, help="runs per case at 10,000 SNs")
    ap.add_argument("--old-runs", type=int, default=3,
                    help="seeds at 10,000 SNs also run with the sequential K search (about 3-5 min each)")
    ap.add_argument("--quick", action="store_true", help="one run per case, no old runs, no reference check")
    ap.add_argument("--report-from", type=Path, default=None, metavar="CSV",
                    help="no timed runs: rebuild speed.md from the runs in CSV (reference check and profiles rerun)")
    args = ap.parse_args(argv)
    ref = load_reference()
    rows, profiles = [], {}
    for case in CASES:
        for n_init in (10, 1):
            runs = 1 if args.quick else (args.runs if case.startswith("paper") else args.large_runs)
            for seed in range(0 if args.report_from else runs):
                rows.append(_row(case, n_init, seed, "auto"))
                if case == "large-10000" and n_init == 10 and not args.quick and seed < args.old_runs:
                    rows.append(_row(case, n_init, seed, "sequential"))
            if n_init == 10:
                profiles[(case, n_init)] = profile_once(ScenarioParams(**CASES[case], kmeans_n_init=n_init), 0)
    ref_df = None
    if not args.quick:
        print("checking the paper-scale reference ...", flush=True)
        ref_df = check_reference(ref)
    df = pd.read_csv(args.report_from) if args.report_from else pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.report_from:
        df.to_csv(args.out / "speed.csv", index=False)
    (args.out / "speed.md").write_text(_report(df, ref_df, ref, profiles, argv, args.report_from))
    print((args.out / "speed.md").read_text())


if __name__ == "__main__":
    main()
