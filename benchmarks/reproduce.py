"""The paper's simulation (section IV), reproduced: Fig. 2 and both panels of Fig. 3.

Experiments (``--experiments``, comma-separated, default all):

``a``
    8 km x 8 km, 1000 SNs, the paper's parameters (``ScenarioParams()``,
    ``clustering="kmeans"``, Algorithm 1 as written), seeds ``0..S-1``: K, M,
    TTP, CSTP, PMTP and T_low per seed; the Fig. 2 panels for seed 0.
``clustering``
    The same with ``clustering="balanced"`` (size-capped K-means), and for
    both clusterings the K that the capacity alone and the radius alone would
    stop at (why Algorithm 1 ends with more clusters than the paper's 19).
``b``
    Completion time against the number of SNs, 200..1400 step 200.
``c``
    Completion time against ``gamma_G2U_th``, 10..30 dB step 2.5 dB.
``beta``
    The unknown ``beta_0``: -42..-34 dB step 1 dB and -38.5 dB, ``--beta-seeds``
    seeds (default 5), both clusterings: radii, K, M and the completion times.
``calibrated``
    At ``beta_0 = CALIBRATED_BETA`` (-38.5 dB, where size-capped clusters give
    about 19 clusters and 3 UAVs): (a) with both clusterings, and (b) with
    ``clustering="balanced"``.

Every run is one (parameters, seed): scenario, Algorithm 1, regions, the
certified lower bound of eq. (28) and the three planners through
``heuristics.base.run_method`` (so every returned plan has passed the
verifier; a ``PlanningError`` becomes a failure row with its reason). Runs are
cached under ``OUT/cache/`` by a hash of the full parameters and the seed, so
an interrupted command resumes, and a run shared by two experiments (the
paper's point is in a, b and c) is made once. ``--fresh`` ignores the cache.

Run: ``python -m benchmarks.reproduce`` (everything, 20 seeds, 2 workers).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from seamless.scenario import ScenarioParams, generate_scenario, params_to_dict

__all__ = [
    "EXPERIMENTS",
    "METHODS",
    "Job",
    "jobs_for",
    "run_one",
    "clustering_diagnostic",
    "run_jobs",
    "summarise",
    "main",
]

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

DEFAULT_OUT = Path("results/reproduction")

#: The paper's reported numbers (MODEL.md section 10).
PAPER = {
    "K": 19, "M": 3, "ttp": 1664.4, "cstp": 1564.6, "pmtp": 1068.9,
    "pmtp_vs_ttp_pct": 35.8, "pmtp_vs_cstp_pct": 31.7,
    "b_pmtp_vs_ttp_pct": 37.5, "b_pmtp_vs_cstp_pct": 38.4,
    "b_gap_pct": 1.0, "b_gap_1200_pct": 0.1,
}


# --------------------------------------------------------------------- jobs


@dataclasses.dataclass(frozen=True)
class Job:
    """One run of one experiment: the scenario overrides (on top of ``base``) and a seed.

    ``param`` names the swept quantity and ``value`` its value (``"paper"`` and
    ``None`` for the single-point experiments a and clustering).
    """

    experiment: str
    param: str
    value: float | None
    seed: int
    overrides: tuple[tuple[str, Any], ...]
    kind: str = "run"  # "run" or "kdiag"

    def params(self, base: dict[str, Any] | None = None) -> ScenarioParams:
        kw = dict(base or {})
        kw.update(dict(self.overrides))
        return ScenarioParams(**kw)

    def key(self, base: dict[str, Any] | None = None) -> str:
        """Hash of everything the run's numbers depend on (not the experiment's name)."""
        blob = json.dumps({"kind": self.kind, "params": params_to_dict(self.params(base)), "seed": self.seed},
                          sort_keys=True)
        return hashlib.sha1(blob.encode()).hexdigest()[:16]


def jobs_for(experiment: str, seeds: int, beta_seeds: int = 5,
             grids: dict[str, Sequence[Any]] | None = None) -> list[Job]:
    """The runs of one experiment. ``grids`` may replace a sweep's values (tests, quick looks)."""
    grids = grids or {}
    out: list[Job] = []
    if experiment == "a":
        out = [Job("a", "paper", None, s, (("clustering", "kmeans"),)) for s in range(seeds)]
    elif experiment == "clustering":
        out = [Job("clustering", "paper", None, s, (("clustering", "balanced"),)) for s in range(seeds)]
        out += [Job("clustering", "paper", None, s, (("clustering", c),), kind="kdiag")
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
        raise ValueError(f"unknown experiment {experiment!r}; known: {', '.join(EXPERIMENTS)}")
    return out


# --------------------------------------------------------------------- one run


def run_one(params: ScenarioParams, seed: int) -> dict[str, Any]:
    """Scenario, Algorithm 1, T_low and the three planners at one (parameters, seed).

    Returns ``{"instance": {...}, "methods": [{...}, ...]}``: the instance's
    facts (K, M, radii, T_low and its per-UAV terms) and one dict per method
    (completion, hover and flight time, planning wall time, whether the
    verifier accepted the plan, or the error).
    """
    from heuristics.base import PlanningError, run_method
    from heuristics.bound import lower_bound
    from seamless.build import build_instance

    t0 = time.perf_counter()
    built = build_instance(generate_scenario(params, seed))
    build_s = time.perf_counter() - t0
    inst, cl, rad = built.instance, built.clustering, built.radii
    t0 = time.perf_counter()
    lb = lower_bound(inst)
    bound_s = time.perf_counter() - t0
    t_m = sorted((u.t_tsp for u in lb.per_uav), reverse=True)
    far = float(np.max(np.linalg.norm(inst.cp_xy - np.asarray(inst.bs), axis=1)))
    facts = {
        "K": inst.num_cps, "M": inst.num_uavs,
        "r_g2u": rad.g2u, "r_u2u": rad.u2u, "r_u2b": rad.u2b,
        "k_rounds": cl.num_rounds, "n_max": cl.n_max, "n_min": int(cl.sizes.min()), "d_max": cl.d_max,
        "farthest_cp": far, "hover_total": float(sum(cp.hover for cp in inst.cps)),
        "t_low": lb.t_low, "certified": lb.certified, "tours_optimal": lb.tours_optimal,
        "slowest_uav": lb.slowest, "t_m_second": t_m[1] if len(t_m) > 1 else 0.0,
        "t_low_hover": lb.per_uav[lb.slowest].hover,
        "t_low_flight": lb.per_uav[lb.slowest].tour_lower_bound / inst.v_max,
        "t_m": [u.t_tsp for u in lb.per_uav], "cps_per_uav": [len(u.cps) for u in lb.per_uav],
        "hover_m": [u.hover for u in lb.per_uav],
        "build_s": build_s, "bound_s": bound_s,
    }
    rows = []
    for name in METHODS:
        row: dict[str, Any] = {"method": name}
        t0 = time.perf_counter()
        try:
            res = run_method(name, inst)
        except PlanningError as exc:
            row.update(feasible=False, error=f"PlanningError: {exc}", wall_s=time.perf_counter() - t0)
        except Exception as exc:  # a bug, not a planning failure: recorded as such, never dropped
            row.update(feasible=False, error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        else:
            mg = res.report.margins
            row.update(
                feasible=bool(res.report.feasible), error="",
                completion_time=res.times.completion_time, hover_time=res.times.hover_time,
                flight_time=res.times.flight_time, wall_s=res.wall_s,
                margin_u2b=mg.u2b, margin_u2u=mg.u2u, margin_d_safe=mg.d_safe,
                num_stages=len(res.stage_plan.stages) if res.stage_plan is not None else None,
                info=_info_summary(res.info),
            )
        rows.append(row)
    return {"instance": facts, "methods": rows}


#: Planner facts kept per run (dicts of counts per UAV are summed).
INFO_KEYS = ("matched", "joined", "inserted", "separation_repairs", "p3_solves", "slowest_uav",
             "separation_fixes", "via_stages", "relaxed", "idle_moves", "pass_kept",
             "spacing", "wait_s", "near_bs_passages", "tour_proven_optimal", "tour_length")


def _info_summary(info: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in INFO_KEYS:
        if k not in info:
            continue
        v = info[k]
        if isinstance(v, dict):
            v = sum(x for x in v.values() if isinstance(x, (int, float)))
        if isinstance(v, (bool, int, float, str)):
            out[k] = v
    return out


def clustering_diagnostic(params: ScenarioParams, seed: int) -> dict[str, Any]:
    """Which limit makes Algorithm 1 stop where it does, at one (parameters, seed).

    Algorithm 1 run three times with the same clusterer and seed: as written
    (both limits), with the capacity ``N_th`` alone (``r_G2U`` made
    unbounded) and with the radius alone (``N_th = N``, so K starts at 1).
    """
    from seamless.channel import radii
    from seamless.clustering import cluster_sns

    sc = generate_scenario(params, seed)
    r = radii(params).g2u
    both = cluster_sns(sc, r, seed=seed)
    cap_only = cluster_sns(sc, 1e12, seed=seed)
    sc_r = dataclasses.replace(sc, params=dataclasses.replace(params, n_th=params.num_sns))
    radius_only = cluster_sns(sc_r, r, seed=seed)
    return {"instance": {
        "K": both.k, "K_capacity_only": cap_only.k, "K_radius_only": radius_only.k,
        "d_max_capacity_only": cap_only.d_max, "n_max_radius_only": radius_only.n_max,
        "r_g2u": r, "k_initial": both.k_initial,
    }, "methods": []}


def _work(kind: str, params_dict: dict[str, Any], seed: int) -> tuple[dict[str, Any], float]:
    params = ScenarioParams(**{k: (tuple(v) if k == "bs" else v) for k, v in params_dict.items()})
    t0 = time.perf_counter()
    out = run_one(params, seed) if kind == "run" else clustering_diagnostic(params, seed)
    return out, time.perf_counter() - t0


def _init_worker() -> None:
    # Imports first, so that no run's time includes them.
    import seamless.build  # noqa: F401
    from seamless.method import load_methods

    load_methods()
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)
    except ImportError:  # pragma: no cover
        pass


def _cost(job: Job) -> float:
    """Rough relative cost, to start the slow runs first (K grows as r_G2U shrinks)."""
    p = job.params()
    if job.kind == "kdiag":
        return 1.0
    from seamless.channel import r_g2u

    return (p.area_x * p.area_y / r_g2u(p) ** 2) ** 1.5 * (1.0 + p.num_sns / 1000.0)


def run_jobs(jobs: Sequence[Job], cache_dir: Path | None, workers: int = 2,
             base: dict[str, Any] | None = None, fresh: bool = False,
             log: Any = None) -> tuple[dict[str, dict[str, Any]], dict[str, float]]:
    """Run every distinct job once (cached under ``cache_dir``); returns results and compute seconds by key."""
    results: dict[str, dict[str, Any]] = {}
    secs: dict[str, float] = {}
    todo: dict[str, Job] = {}
    for job in jobs:
        k = job.key(base)
        if k in results or k in todo:
            continue
        f = cache_dir / f"{k}.json" if cache_dir is not None else None
        if f is not None and not fresh and f.exists():
            blob = json.loads(f.read_text())
            results[k], secs[k] = blob["result"], blob["compute_s"]
        else:
            todo[k] = job
    if not todo:
        return results, secs
    order = sorted(todo, key=lambda k: -_cost(todo[k]))

    def done(k: str, out: dict[str, Any], s: float) -> None:
        results[k], secs[k] = out, s
        if cache_dir is not None:
            cache_dir.mkdir(parents=True, exist_ok=True)
            j = todo[k]
            blob = {"kind": j.kind, "seed": j.seed, "params": params_to_dict(j.params(base)),
                    "compute_s": s, "result": out}
            tmp = cache_dir / f"{k}.json.tmp"
            tmp.write_text(json.dumps(blob))
            tmp.replace(cache_dir / f"{k}.json")
        if log is not None:
            j = todo[k]
            log(f"  [{sum(1 for x in todo if x in results)}/{len(todo)}] {j.experiment} {j.param}={j.value} "
                f"{dict(j.overrides).get('clustering', '')} seed {j.seed}: {s:.1f} s")

    if workers <= 1:
        _init_worker()
        for k in order:
            j = todo[k]
            out, s = _work(j.kind, params_to_dict(j.params(base)), j.seed)
            done(k, out, s)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
            futs = {pool.submit(_work, todo[k].kind, params_to_dict(todo[k].params(base)), todo[k].seed): k
                    for k in order}
            for fut in as_completed(futs):
                out, s = fut.result()
                done(futs[fut], out, s)
    return results, secs


# --------------------------------------------------------------------- tables


def rows_for(jobs: Iterable[Job], results: dict[str, dict[str, Any]], base: dict[str, Any] | None = None
             ) -> pd.DataFrame:
    """One row per (experiment, parameter value, seed, method) of the "run" jobs."""
    rows = []
    for job in jobs:
        if job.kind != "run":
            continue
        res = results[job.key(base)]
        facts = {k: v for k, v in res["instance"].items() if not isinstance(v, list)}
        p = job.params(base)
        for m in res["methods"]:
            rows.append({
                "experiment": job.experiment, "param": job.param, "value": job.value, "seed": job.seed,
                "clustering": p.clustering, "num_sns": p.num_sns, "gamma_g2u_db": p.gamma_g2u_db,
                "beta_0_db": p.beta_0_db, "area_x": p.area_x, "area_y": p.area_y,
                **{"method": m["method"], "completion_time": m.get("completion_time", math.nan),
                   "hover_time": m.get("hover_time", math.nan), "flight_time": m.get("flight_time", math.nan),
                   "wall_s": m.get("wall_s", math.nan), "feasible": m["feasible"], "error": m.get("error", "")},
                **facts,
                "t_m": " ".join(f"{x:.3f}" for x in res["instance"]["t_m"]),
                "cps_per_uav": " ".join(str(x) for x in res["instance"]["cps_per_uav"]),
                "hover_m": " ".join(f"{x:.3f}" for x in res["instance"]["hover_m"]),
                "margin_u2b": m.get("margin_u2b"), "margin_u2u": m.get("margin_u2u"),
                "margin_d_safe": m.get("margin_d_safe"), "num_stages": m.get("num_stages"),
                **{f"info_{k}": v for k, v in (m.get("info") or {}).items()},
            })
    df = pd.DataFrame(rows)
    if len(df):
        df["gap_to_t_low_pct"] = 100.0 * (df.completion_time - df.t_low) / df.t_low
        df.loc[~df.method.isin(REGION_METHODS), "gap_to_t_low_pct"] = math.nan
    return df


def kdiag_rows(jobs: Iterable[Job], results: dict[str, dict[str, Any]], base: dict[str, Any] | None = None
               ) -> pd.DataFrame:
    rows = []
    for job in jobs:
        if job.kind != "kdiag":
            continue
        rows.append({"clustering": job.params(base).clustering, "seed": job.seed,
                     **results[job.key(base)]["instance"]})
    return pd.DataFrame(rows)


def _ci95(s: pd.Series) -> float:
    from scipy.stats import t

    s = s.dropna()
    n = len(s)
    if n < 2:
        return math.nan
    return float(t.ppf(0.975, n - 1) * s.std(ddof=1) / math.sqrt(n))


def summarise(df: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Per group and method: runs, failures, mean, std, 95 % t half-width of T; K, M, T_low means."""
    g = df.groupby(list(by) + ["method"], sort=True)
    out = g.agg(
        runs=("completion_time", "size"),
        failures=("feasible", lambda s: int((~s.astype(bool)).sum())),
        mean=("completion_time", "mean"), std=("completion_time", "std"),
        ci95=("completion_time", _ci95),
        hover_mean=("hover_time", "mean"), flight_mean=("flight_time", "mean"),
        wall_mean=("wall_s", "mean"),
        K_mean=("K", "mean"), M_mean=("M", "mean"),
        t_low_mean=("t_low", "mean"), t_low_std=("t_low", "std"), t_low_ci95=("t_low", _ci95),
        gap_pct_mean=("gap_to_t_low_pct", "mean"),
    ).reset_index()
    return out


def wide(df: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """One row per group: K, M, the three methods' mean T, T_low; PMTP's reductions and gap (ratios of means)."""
    s = summarise(df, by)
    piv = s.pivot_table(index=list(by), columns="method", values=["mean", "ci95", "failures"])
    piv.columns = [f"{m}_{stat}" for stat, m in piv.columns]
    first = s.groupby(list(by)).agg(runs=("runs", "max"), K_mean=("K_mean", "first"), M_mean=("M_mean", "first"),
                                    t_low_mean=("t_low_mean", "first"), t_low_ci95=("t_low_ci95", "first"))
    out = first.join(piv).reset_index()
    out["pmtp_vs_ttp_pct"] = 100 * (out.ttp_mean - out.pmtp_mean) / out.ttp_mean
    out["pmtp_vs_cstp_pct"] = 100 * (out.cstp_mean - out.pmtp_mean) / out.cstp_mean
    out["pmtp_gap_pct"] = 100 * (out.pmtp_mean - out.t_low_mean) / out.t_low_mean
    return out


# --------------------------------------------------------------------- figures


def plot_sweep(w: pd.DataFrame, x: str, xlabel: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    style = {"ttp": ("TTP", "tab:blue", "o"), "cstp": ("CSTP", "tab:orange", "s"),
             "pmtp": ("PMTP", "tab:green", "^"), "t_low": ("T_low (eq. 28)", "k", "")}
    for m, (label, col, mk) in style.items():
        mean = w[f"{m}_mean"] if m != "t_low" else w.t_low_mean
        ci = w[f"{m}_ci95"] if m != "t_low" else w.t_low_ci95
        ax.plot(w[x], mean, marker=mk or None, ls="--" if m == "t_low" else "-", color=col, label=label)
        ax.fill_between(w[x], mean - ci, mean + ci, color=col, alpha=0.18, lw=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("completion time (s)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig2(params: ScenarioParams, seed: int, path: Path) -> dict[str, float]:
    """Fig. 2 of the paper for one seed: clusters and regions, then TTP, CSTP, PMTP."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from heuristics.base import run_method
    from seamless.build import build_instance
    from seamless.plotting import plot_plan, plot_scenario, save

    built = build_instance(generate_scenario(params, seed))
    inst = built.instance
    fig, axes = plt.subplots(2, 2, figsize=(12.5, 12.5))
    plot_scenario(built.scenario.sns_xy, built.clustering.labels, inst, ax=axes[0, 0],
                  title=f"(a) {inst.num_cps} clusters, {inst.num_uavs} subregions "
                        f"(seed {seed}, {params.clustering}, beta_0 = {params.beta_0_db:g} dB)")
    times = {}
    for ax, (tag, m) in zip(axes.flat[1:], (("b", "ttp"), ("c", "cstp"), ("d", "pmtp"))):
        res = run_method(m, inst)
        times[m] = res.times.completion_time
        plot_plan(inst, res.plan, ax=ax, sns_xy=built.scenario.sns_xy,
                  title=f"({tag}) {m.upper()} ({res.times.completion_time:.1f} s)")
    save(axes[0, 0], path)
    return times


# --------------------------------------------------------------------- analysis


def per_seed_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per seed with K, M, the three T, T_low, the verdicts and PMTP's excess over T_low."""
    piv = df.pivot_table(index="seed", columns="method", values="completion_time")
    for m in METHODS:
        if m not in piv:
            piv[m] = math.nan
    feas = df.groupby("seed").feasible.all()
    first = df.groupby("seed").agg(K=("K", "first"), M=("M", "first"), t_low=("t_low", "first"),
                                   certified=("certified", "first"), tours_optimal=("tours_optimal", "first"),
                                   t2=("t_m_second", "first"))
    out = first.join(piv[list(METHODS)]).join(feas.rename("verified")).reset_index()
    out["gap_pct"] = 100 * (out.pmtp - out.t_low) / out.t_low
    out["second_pct"] = 100 * out.t2 / out.t_low
    return out


def point_summary(t: pd.DataFrame) -> dict[str, float]:
    """Means over the seeds of a per-seed table; reductions and gap as ratios of the means."""
    m = t.mean(numeric_only=True)
    return {
        "n": len(t), "K": m.K, "K_min": t.K.min(), "K_max": t.K.max(),
        "M": m.M, "M2": int((t.M == 2).sum()), "M3": int((t.M == 3).sum()), "M4": int((t.M >= 4).sum()),
        "ttp": m.ttp, "cstp": m.cstp, "pmtp": m.pmtp, "t_low": m.t_low,
        "ttp_sd": t.ttp.std(ddof=1), "cstp_sd": t.cstp.std(ddof=1), "pmtp_sd": t.pmtp.std(ddof=1),
        "vs_ttp": 100 * (m.ttp - m.pmtp) / m.ttp, "vs_cstp": 100 * (m.cstp - m.pmtp) / m.cstp,
        "gap": 100 * (m.pmtp - m.t_low) / m.t_low, "cstp_slower": int((t.cstp > t.ttp).sum()),
        "cstp_vs_ttp": 100 * (m.cstp - m.ttp) / m.ttp,
    }


def region_area_shares(r_u2b: float, r_u2u: float, area_x: float = 8000.0, area_y: float = 8000.0,
                       grid: int = 800) -> list[float]:
    """Share of the square (BS at the corner) in each region of eq. (18), on a midpoint grid."""
    xs = (np.arange(grid) + 0.5) * area_x / grid
    ys = (np.arange(grid) + 0.5) * area_y / grid
    d = np.hypot(*np.meshgrid(xs, ys))
    reg = np.where(d <= r_u2b, 0, np.ceil((d - r_u2b) / r_u2u)).astype(int)
    counts = np.bincount(reg.ravel())
    return list(counts / counts.sum())


def analyse(run_df: pd.DataFrame, kd: pd.DataFrame) -> dict[str, Any]:
    """Every frame and number the report states."""
    A: dict[str, Any] = {}
    if not len(run_df):
        return A
    e = run_df.experiment
    if (e == "a").any():
        A["a_kmeans"] = per_seed_table(run_df[e == "a"])
    if (e == "clustering").any():
        A["a_balanced"] = per_seed_table(run_df[e == "clustering"])
    cal = run_df[e == "calibrated"]
    if len(cal):
        A["cal_beta"] = float(cal.beta_0_db.iloc[0])
        if (cal.param == "paper").any():
            A["cal_kmeans"] = per_seed_table(cal[cal.param == "paper"])
        c1000 = cal[(cal.param == "num_sns") & (cal.value == 1000)]
        if len(c1000):
            A["cal_balanced"] = per_seed_table(c1000)
        cb = cal[cal.param == "num_sns"]
        A["cal_b"] = wide(cb, ["value"])
    for exp in ("b", "c"):
        if (e == exp).any():
            A[exp] = wide(run_df[e == exp], ["value"])
    d = run_df[e == "beta"]
    if len(d):
        w = wide(d, ["clustering", "value"])
        extra = d[d.method == "pmtp"].groupby(["clustering", "value"]).agg(
            r_g2u=("r_g2u", "first"), r_u2u=("r_u2u", "first"), r_u2b=("r_u2b", "first"),
            K_min=("K", "min"), K_max=("K", "max"),
            M2=("M", lambda s: int((s == 2).sum())), M3=("M", lambda s: int((s == 3).sum())),
            M4=("M", lambda s: int((s >= 4).sum())), far=("farthest_cp", "mean"),
            load2=("t_m_second", "mean"), hover_total=("hover_total", "mean"),
        ).reset_index()
        w = w.merge(extra, on=["clustering", "value"])
        w["second_over_t_low_pct"] = 100 * w.load2 / w.t_low_mean
        w["reach3"] = w.r_u2b + 2 * w.r_u2u
        A["beta"] = w
    if len(kd):
        A["kd"] = kd.groupby("clustering").agg(
            seeds=("seed", "size"), K=("K", "mean"), Kc=("K_capacity_only", "mean"),
            Kc_min=("K_capacity_only", "min"), Kc_max=("K_capacity_only", "max"),
            Kr=("K_radius_only", "mean"), Kr_min=("K_radius_only", "min"), Kr_max=("K_radius_only", "max"),
            dcap=("d_max_capacity_only", "mean"), r=("r_g2u", "first")).reset_index()
    # PMTP's excess over T_low against how evenly the two busiest regions are loaded
    p = run_df[(run_df.method == "pmtp") & run_df.feasible.astype(bool)].copy()
    p = p[p.experiment != "c"]  # c repeats b's point and changes K far more than the load shares
    if len(p):
        p = p.drop_duplicates(["seed", "num_sns", "gamma_g2u_db", "beta_0_db", "clustering"])
        p["second_pct"] = 100 * p.t_m_second / p.t_low
        p["extra_hover"] = p.hover_time - p.t_low_hover
        p["extra_flight"] = p.flight_time - p.t_low_flight
        bins = [0, 50, 65, 80, 90, 101]
        p["bin"] = pd.cut(p.second_pct, bins, right=False)
        A["gap_bins"] = p.groupby("bin", observed=True).agg(
            runs=("gap_to_t_low_pct", "size"), gap=("gap_to_t_low_pct", "mean"),
            gap_max=("gap_to_t_low_pct", "max"), extra_hover=("extra_hover", "mean"),
            extra_flight=("extra_flight", "mean")).reset_index()
        A["gap_corr"] = float(p[["gap_to_t_low_pct", "second_pct"]].corr().iloc[0, 1])
        A["gap_runs"] = len(p)
    a = run_df[(e == "a")]
    if len(a):
        pm = a[a.method == "pmtp"]
        A["a_extra_hover"] = float((pm.hover_time - pm.t_low_hover).mean())
        A["a_extra_flight"] = float((pm.flight_time - pm.t_low_flight).mean())
        for k in ("info_matched", "info_joined", "info_inserted"):
            if k in pm:
                A["a_" + k] = float(pm[k].mean())
        cs, tt = a[a.method == "cstp"], a[a.method == "ttp"]
        A["a_cstp_flight"] = float(cs.flight_time.mean())
        A["a_ttp_flight"] = float(tt.flight_time.mean())
        A["a_hover_total"] = float(tt.hover_time.mean())
        r = a.iloc[0]
        A["a_radii"] = (float(r.r_g2u), float(r.r_u2u), float(r.r_u2b))
        A["a_area_shares"] = region_area_shares(float(r.r_u2b), float(r.r_u2u), float(r.area_x), float(r.area_y))
    if len(cal):
        r = cal.iloc[0]
        A["cal_radii"] = (float(r.r_g2u), float(r.r_u2u), float(r.r_u2b))
        A["cal_area_shares"] = region_area_shares(float(r.r_u2b), float(r.r_u2u), float(r.area_x), float(r.area_y))
        cb = cal[(cal.param == "num_sns") & (cal.value == 1000)]
        A["cal_cstp_flight"] = float(cb[cb.method == "cstp"].flight_time.mean())
        A["cal_ttp_flight"] = float(cb[cb.method == "ttp"].flight_time.mean())
        A["cal_hover_total"] = float(cb[cb.method == "ttp"].hover_time.mean())
    if len(a):
        far = a.drop_duplicates("seed")
        A["a_far_M4"] = (float(far[far.M >= 4].farthest_cp.min()), float(far[far.M >= 4].farthest_cp.max())) \
            if (far.M >= 4).any() else (math.nan, math.nan)
    if len(cal):
        g = cal[(cal.param == "num_sns") & (cal.method == "pmtp")]
        A["cal_tight_seeds"] = {float(v): (int((d.gap_to_t_low_pct <= 0.1).sum()), len(d)) for v, d in g.groupby("value")}
    if "a_kmeans" in A and "a_balanced" in A:
        j = A["a_kmeans"].merge(A["a_balanced"], on="seed", suffixes=("_k", "_b"))
        A["same_K_seeds"] = int((j.K_k == j.K_b).sum())
    return A


# --------------------------------------------------------------------- report


def _f(x: Any, nd: int = 1) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "n/a"
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.{nd}f}"


def _md_table(df: pd.DataFrame, cols: Sequence[tuple[str, str, int | None]]) -> list[str]:
    lines = ["| " + " | ".join(h for _, h, _ in cols) + " |", "| " + " | ".join("---" for _ in cols) + " |"]
    for _, r in df.iterrows():
        cells = []
        for c, _, nd in cols:
            v = r[c]
            if nd is None:
                cells.append(str(v))
            elif isinstance(v, (bool, np.bool_)):
                cells.append("yes" if v else "NO")
            else:
                cells.append(_f(v, nd))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _seed_table_lines(t: pd.DataFrame) -> list[str]:
    L = _md_table(t, [("seed", "seed", None), ("K", "K", 0), ("M", "M", 0), ("ttp", "TTP (s)", 1),
                      ("cstp", "CSTP (s)", 1), ("pmtp", "PMTP (s)", 1), ("t_low", "T_low (s)", 1),
                      ("gap_pct", "PMTP over T_low (%)", 1), ("second_pct", "T_2nd / T_low (%)", 0),
                      ("verified", "all 3 verified", 0), ("certified", "T_low certified", 0)])
    num = t[["K", "M", "ttp", "cstp", "pmtp", "t_low", "gap_pct", "second_pct"]]
    for name, v in (("mean", num.mean()), ("std", num.std(ddof=1))):
        L.append(f"| **{name}** | " + " | ".join(_f(x, 2 if c in ("K", "M") else (0 if c == "second_pct" else 1))
                                                 for c, x in v.items()) + " | | |")
    s = point_summary(t)
    L += ["", f"{s['n']} seeds; M = 2 / 3 / 4: {s['M2']} / {s['M3']} / {s['M4']}; K from {int(s['K_min'])} to "
          f"{int(s['K_max'])}. PMTP below TTP by {_f(s['vs_ttp'])} %, below CSTP by {_f(s['vs_cstp'])} %, above "
          f"T_low by {_f(s['gap'])} % (ratios of the means); CSTP slower than TTP on {s['cstp_slower']} of "
          f"{s['n']} seeds.", ""]
    return L


SWEEP_COLS = [("value", "", 1), ("K_mean", "K", 2), ("M_mean", "M", 2), ("ttp_mean", "TTP (s)", 1),
              ("ttp_ci95", "+-", 1), ("cstp_mean", "CSTP (s)", 1), ("cstp_ci95", "+-", 1),
              ("pmtp_mean", "PMTP (s)", 1), ("pmtp_ci95", "+-", 1), ("t_low_mean", "T_low (s)", 1),
              ("t_low_ci95", "+-", 1),
              ("pmtp_vs_ttp_pct", "PMTP below TTP (%)", 1), ("pmtp_vs_cstp_pct", "PMTP below CSTP (%)", 1),
              ("pmtp_gap_pct", "PMTP over T_low (%)", 1)]


def _sweep_lines(w: pd.DataFrame, xlabel: str, nd: int, what: str, png: str) -> list[str]:
    n = int(w.runs.max())
    L = [f"Means over {n} seeds (0-{n - 1}); `+-` is the 95 % confidence half-width of the mean "
         f"(t-distribution, {n - 1} degrees of freedom). Reductions and the gap are ratios of the means. {what}", ""]
    L += _md_table(w, [(c, xlabel if c == "value" else h, nd if c == "value" else d) for c, h, d in SWEEP_COLS])
    L += ["", f"Averaged over the {len(w)} points: PMTP below TTP by {_f(w.pmtp_vs_ttp_pct.mean())} %, below CSTP "
          f"by {_f(w.pmtp_vs_cstp_pct.mean())} %, above T_low by {_f(w.pmtp_gap_pct.mean())} %; CSTP slower than "
          f"TTP at {int((w.cstp_mean > w.ttp_mean).sum())} of {len(w)} points. "
          f"Failures: {int(w[[f'{m}_failures' for m in METHODS]].to_numpy().sum())}.", "",
          f"![{png}]({png})", ""]
    return L


def _at(w: pd.DataFrame, value: float, col: str) -> float:
    r = w[np.isclose(w.value, value)]
    return float(r[col].iloc[0]) if len(r) else math.nan


def _beta_at(A: dict[str, Any], clustering: str, value: float, col: str) -> float:
    w = A.get("beta")
    if w is None:
        return math.nan
    r = w[(w.clustering == clustering) & np.isclose(w.value, value)]
    return float(r[col].iloc[0]) if len(r) else math.nan


def _rel(S: dict[str, dict[str, float]], key: str, col: str, ref: float) -> float:
    """|ours - ref| / ref in per cent (signed: ours above is positive)."""
    return 100 * (S[key][col] - ref) / ref if key in S else math.nan


def comparison(A: dict[str, Any]) -> list[str]:
    """The paper's reported numbers beside ours, one row each, with what we measured and why it differs."""
    P = PAPER
    cols = [("a_kmeans", "ours: Algorithm 1 as written (`kmeans`), beta_0 = -40 dB"),
            ("a_balanced", "ours: `balanced`, beta_0 = -40 dB"),
            ("cal_balanced", f"ours: `balanced`, beta_0 = {_f(A.get('cal_beta'), 1)} dB")]
    S = {k: point_summary(A[k]) for k, _ in cols if k in A}
    if not S:
        return []

    def cell(k: str, fn) -> str:
        return fn(S[k]) if k in S else "not run"

    def sd(key: str):
        return lambda s: f"{_f(s[key])} +- {_f(s[key + '_sd'])}"

    kd = A.get("kd")
    kdk = kd[kd.clustering == "kmeans"].iloc[0] if kd is not None and (kd.clustering == "kmeans").any() else None
    kdb = kd[kd.clustering == "balanced"].iloc[0] if kd is not None and (kd.clustering == "balanced").any() else None
    g2u, u2u, u2b = A.get("a_radii", (math.nan,) * 3)
    cg2u = A.get("cal_radii", (math.nan,) * 3)[0]
    why_K = (f"Algorithm 1 stops at the first K where every SN is within r_G2U and no cluster exceeds N_th = 60. "
             f"At -40 dB (r_G2U = {_f(g2u, 0)} m) the radius binds: "
             + (f"the radius alone stops at K = {_f(kdk.Kr, 1)}, the capacity alone at {_f(kdk.Kc, 1)} "
                f"(`kmeans`) or {_f(kdb.Kc, 1)} (`balanced`). " if kdk is not None and kdb is not None else "")
             + "Both must change to reach 19: k-means' clusters exceed 60 SNs until K is about 22, however large "
               "r_G2U; size-capped clusters come down to about 19 once r_G2U is about 1.4 km"
             + (f" (K = {_f(_beta_at(A, 'balanced', -39.0, 'K_mean'), 1)} at "
                f"{_f(_beta_at(A, 'balanced', -39.0, 'r_g2u'), 0)} m, {_f(S['cal_balanced']['K'], 2)} at "
                f"{_f(cg2u, 0)} m)." if "cal_balanced" in S else "."))
    why_M = (f"Eq. (17) from the farthest CP: at -40 dB three UAVs reach r_U2B + 2 r_U2U = {_f(u2b + 2 * u2u, 0)} m, "
             f"and the CP of the corner cluster lies farther ({_f(A.get('a_far_M4', (math.nan,))[0] / 1000, 2)}-"
             f"{_f(A.get('a_far_M4', (math.nan, math.nan))[1] / 1000, 2)} km) on "
             f"{S['a_kmeans']['M4'] if 'a_kmeans' in S else 'n/a'} of 20 seeds: a 4th UAV that owns one CP. "
             f"From -39 dB three UAVs reach past the diagonal (11314 m): M = 3 on every seed.")
    ttp_why = (f"TTP = exact tour of all CPs / v_max + all hovers: {_f(A.get('a_ttp_flight'), 0)} s + "
               f"{_f(A.get('a_hover_total'), 0)} s at -40 dB. With about 19 CPs the tour is shorter "
               f"({_f(A.get('cal_ttp_flight'), 0)} s) while the hover stays about the same "
               f"({_f(A.get('cal_hover_total'), 0)} s: larger clusters offset the higher SNR), and TTP comes within "
               f"{_f(abs(_rel(S, 'cal_balanced', 'ttp', P['ttp'])), 1)} % of the paper's value.")
    cstp_why = (f"CSTP serves one CP at a time in angular order and every flight between two stages is on the "
                f"critical path; the hovers total the same as TTP's, so CSTP can beat TTP only if its legs are "
                f"shorter than the one-UAV tour. They are not: the angular order zig-zags across each ring "
                f"({_f(A.get('a_cstp_flight'), 0)} s of flight against TTP's {_f(A.get('a_ttp_flight'), 0)} s at "
                f"-40 dB; {_f(A.get('cal_cstp_flight'), 0)} s against {_f(A.get('cal_ttp_flight'), 0)} s at the "
                f"calibrated beta_0). The paper does not say how CSTP times its flights; our reading "
                f"(heuristics/README.md) does not overlap one UAV's flight with another's collection.")
    gb = A.get("gap_bins")
    gap_why = ("T_low is the busiest region's exact tour plus its hovers. PMTP keeps that UAV's tour and fits the "
               "others' CPs into its stages; what does not fit (joined stages that grow, inserted stages) adds to "
               "it. At -40 dB the 8 km square splits into regions of "
               + " / ".join(f"{100 * x:.0f}" for x in A.get("a_area_shares", [])) + " % of its area, so the two "
               "busiest UAVs have almost the same work (T_2nd / T_low = "
               f"{_f(A['a_kmeans'].second_pct.mean() if 'a_kmeans' in A else math.nan, 0)} % on average"
               ") and the excess is large. At the calibrated beta_0 the shares are "
               + " / ".join(f"{100 * x:.0f}" for x in A.get("cal_area_shares", [])) + " %, one region dominates, "
               "and PMTP comes within a few per cent of T_low, as in the paper.")
    rows: list[tuple[str, str, str, str, str, str]] = []

    def add(q: str, paper: str, fn, why: str) -> None:
        rows.append((q, paper, cell("a_kmeans", fn), cell("a_balanced", fn), cell("cal_balanced", fn), why))

    add("clusters K (1000 SNs)", "19", lambda s: f"{_f(s['K'], 2)} ({int(s['K_min'])}-{int(s['K_max'])})", why_K)
    add("subregions M", "3", lambda s: f"{_f(s['M'], 2)} (M = 3 on {s['M3']}, 4 on {s['M4']}, 2 on {s['M2']})", why_M)
    add("TTP (s)", "1664.4", sd("ttp"), ttp_why)
    add("CSTP (s)", "1564.6", sd("cstp"), cstp_why)
    add("PMTP (s)", "1068.9", sd("pmtp"),
        f"{_f(_rel(S, 'a_kmeans', 'pmtp', P['pmtp']), 1)} % above the paper's at -40 dB (more CPs, evenly loaded "
        f"regions: row PMTP over T_low); within {_f(abs(_rel(S, 'cal_balanced', 'pmtp', P['pmtp'])), 1)} % of it at the "
        "calibrated beta_0.")
    dv = [abs(S[k]["vs_ttp"] - P["pmtp_vs_ttp_pct"]) for k in S]
    add("PMTP below TTP (%)", "35.8", lambda s: _f(s["vs_ttp"]),
        f"Within {_f(max(dv), 1)} points of the paper in every column.")
    add("PMTP below CSTP (%)", "31.7", lambda s: _f(s["vs_cstp"]), "Larger than the paper's: our CSTP is slower (row CSTP).")
    add("CSTP against TTP", "CSTP 6.0 % faster", lambda s: f"CSTP {_f(s['cstp_vs_ttp'])} % slower, on {s['cstp_slower']} of {s['n']} seeds",
        "See row CSTP. The paper reports CSTP behind TTP only for more SNs, and explains it by the zig-zag of "
        "the angular order; we see that zig-zag already at the paper's point.")
    add("PMTP over T_low at 1000 SNs (%)", "(not reported)", lambda s: _f(s["gap"]), gap_why)

    b, cb = A.get("b"), A.get("cal_b")

    def sweep_cell(w, fn) -> str:
        return fn(w) if w is not None and len(w) else "not run"

    def add_sweep(q: str, paper: str, fn, why: str) -> None:
        rows.append((q, paper, sweep_cell(b, fn), "not run", sweep_cell(cb, fn), why))

    add_sweep("(b) PMTP below TTP, average over N (%)", "37.5", lambda w: _f(w.pmtp_vs_ttp_pct.mean()),
              "Reproduced within about a point or two.")
    add_sweep("(b) PMTP below CSTP, average over N (%)", "38.4", lambda w: _f(w.pmtp_vs_cstp_pct.mean()),
              "Our CSTP is slower at every N (row CSTP).")
    cbg = (f"{_f(cb.pmtp_gap_pct.min(), 1)} to {_f(cb.pmtp_gap_pct.max(), 1)} %" if cb is not None and len(cb) else "n/a")
    add_sweep("(b) PMTP over T_low, average over N (%)", "1.0", lambda w: _f(w.pmtp_gap_pct.mean()),
              f"Far larger at -40 dB (evenly loaded regions: row PMTP over T_low at 1000 SNs). At the calibrated "
              f"beta_0 the gap is {cbg} at the seven N: about twice the paper's 1.0 %, not far from it.")
    tight = A.get("cal_tight_seeds", {}).get(1200.0)
    add_sweep("(b) PMTP over T_low at 1200 SNs (%)", "0.1", lambda w: _f(_at(w, 1200, "pmtp_gap_pct")),
              "No N of ours averages as close as 0.1 %"
              + (f"; at the calibrated beta_0 and 1200 SNs, {tight[0]} of {tight[1]} seeds are within 0.1 % "
                 "(one scenario, as the paper may have used, can be that close)." if tight else "."))
    add_sweep("(b) completion time grows with N", "yes", lambda w: "yes" if (np.diff(w.pmtp_mean) > 0).all()
              and (np.diff(w.ttp_mean) > 0).all() else "not monotone",
              "More SNs: more hover and (beyond the capacity limit) more CPs.")
    c = A.get("c")
    if c is not None and len(c):
        flat = c[c.K_mean == c.K_mean.iloc[0]]
        cdesc = (f"yes: identical instances for gamma <= {_f(flat.value.max(), 1)} dB (K = {_f(flat.K_mean.iloc[0], 1)}, "
                 f"PMTP {_f(flat.pmtp_mean.iloc[0])} s), then K and T rise to K = {_f(c.K_mean.iloc[-1], 1)}, "
                 f"PMTP {_f(c.pmtp_mean.iloc[-1])} s at {_f(c.value.iloc[-1], 1)} dB")
        rows.append(("(c) T grows with gamma_G2U_th, levels off at low thresholds", "yes", cdesc, "not run", "not run",
                     "Reproduced. Below the knee the radius no longer binds, K is what the capacity N_th allows, and "
                     "the hover times do not depend on the threshold (only on the SNs' actual distances), so the "
                     "instance does not change at all."))
    L = ["| quantity | paper | " + " | ".join(h for _, h in cols) + " | what we measured, and why it differs |",
         "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        L.append("| " + " | ".join(x.replace("|", "/") for x in r) + " |")
    return L


def causes(A: dict[str, Any]) -> list[str]:
    """The longer explanations behind the comparison."""
    L: list[str] = []
    kd = A.get("kd")
    if kd is not None and len(kd):
        L += ["### Why Algorithm 1 gives more clusters than 19", "",
              "Algorithm 1 with the same clusterer and seed, run with both limits (as written), with the capacity "
              "`N_th = 60` alone (`r_G2U` unbounded) and with the radius `r_G2U` alone (`N_th = N`, K from 1), "
              "at beta_0 = -40 dB (experiment `clustering`, `clustering_limits.csv`):", ""]
        L += _md_table(kd, [("clustering", "clustering", None), ("seeds", "seeds", 0), ("K", "K (both limits)", 2),
                            ("Kc", "K, capacity alone", 2), ("Kc_min", "min", 0), ("Kc_max", "max", 0),
                            ("Kr", "K, radius alone", 2), ("Kr_min", "min", 0), ("Kr_max", "max", 0),
                            ("dcap", "largest SN-CP distance, capacity alone (m, mean)", 0), ("r", "r_G2U (m)", 1)])
        L += ["", "- The radius is what binds at -40 dB: with it alone K is already about 24, with the capacity alone "
              "17 (`balanced`) or about 22 (`kmeans`). Size-capped clusters change K only where k-means broke the "
              f"capacity: `kmeans` and `balanced` give the same K on {A.get('same_K_seeds', 'n/a')} of 20 seeds, and "
              "the same plans there.",
              "- Plain k-means cannot give 19 clusters at any beta_0: its clusters are unequal, and it needs K of about "
              "22 before none holds more than 60 SNs (the `kmeans` rows of the beta_0 table level off at K = 22 "
              "from -38 dB). The paper's \"19 clusters with approximately equal load\" points to a size-balanced "
              "clustering and a radius that binds only a little.", ""]
    w = A.get("beta")
    if w is not None and len(w):
        k = w[w.clustering == "balanced"]
        k3 = k[(k.M3 == k.runs)]
        L += ["### The unknown beta_0", "",
              "`beta_0` scales every radius together (section `beta_0` below): a larger beta_0 widens r_G2U (fewer "
              "clusters), r_U2B and r_U2U (fewer UAVs) and raises every SNR (shorter hovers). With `balanced` "
              "clusters, K is (seeds 0-4) "
              + ", ".join(f"{_f(r.K_mean, 1)} at {_f(r.value, 1)} dB" for _, r in k.iterrows() if -39.5 < r.value < -37.5)
              + (f", and M = 3 on every seed from {_f(k3.value.min(), 1)} to {_f(k3.value.max(), 1)} dB" if len(k3) else "")
              + f". We took beta_0 = {_f(A.get('cal_beta'), 1)} dB (experiment `calibrated`, 20 seeds): "
              "a calibration to the paper's K and M, not a measurement; as the free-space gain (lambda / 4 pi)^2 at "
              f"1 m it would be a carrier of {_f(3e8 / (4 * math.pi * 10 ** (A.get('cal_beta', -40) / 20)) / 1e9, 2)} GHz "
              "(-40 dB is 2.39 GHz). Nothing else in the paper's parameter list is missing, so we think this is "
              "the main reason our K and M differ; the clustering method is the other. Only K and M were matched; "
              "TTP, PMTP and PMTP's gap to T_low then come out close to the paper's without further tuning (table "
              "above), which supports this reading. CSTP does not (below).", ""]
    gb = A.get("gap_bins")
    if gb is not None and len(gb):
        L += ["### Why PMTP's gap to T_low is far above 1 % at -40 dB", "",
              f"Over {A['gap_runs']} distinct PMTP runs (experiments a, clustering, b, beta, calibrated), PMTP's "
              "excess over T_low against `T_2nd / T_low`, the second-largest per-UAV term of eq. (28) over the "
              f"largest (correlation {_f(A['gap_corr'], 2)}). Extra hover: PMTP's collecting time beyond the busiest "
              "UAV's own hovers; extra flight: the rest beyond its exact tour.", ""]
        gb = gb.assign(bin=gb["bin"].astype(str))
        L += _md_table(gb, [("bin", "T_2nd / T_low (%)", None), ("runs", "runs", 0),
                            ("gap", "PMTP over T_low, mean (%)", 1), ("gap_max", "max (%)", 1),
                            ("extra_hover", "extra hover (s)", 0), ("extra_flight", "extra flight (s)", 0)])
        L += ["",
              "PMTP (Algorithm 2) keeps the busiest UAV A's tour and serves each neighbour's CP at one of A's stages "
              "when a stage in range exists (eqs. 29-31); otherwise the CP joins a stage, which then lasts longer, "
              "or gets a stage of its own with a (P3) waypoint, which makes A detour or wait. When the neighbour has "
              "nearly as much work as A, most of its CPs cannot be matched and its work adds to A's; when one region "
              "dominates, the others' CPs fit into A's stages and PMTP meets T_low within about a per cent."
              + (f" At -40 dB, per seed, PMTP matches {_f(A.get('a_info_matched'), 1)}, joins "
                 f"{_f(A.get('a_info_joined'), 1)} and inserts {_f(A.get('a_info_inserted'), 1)} CPs of the other UAVs "
                 f"on average, for {_f(A.get('a_extra_hover'), 0)} s of extra hover and "
                 f"{_f(A.get('a_extra_flight'), 0)} s of extra flight." if "a_info_matched" in A else ""),
              "",
              "T_low here is certified (every tour proven optimal); it is the paper's eq. (28). A looser bound, or a "
              "heuristic tour in its place, would make any gap look smaller; we cannot tell what the paper used.", ""]
    return L


def write_report(out: Path, run_df: pd.DataFrame, kd: pd.DataFrame, timings: pd.DataFrame, command: str,
                 fig_times: dict[str, dict[str, float]], figures: dict[str, str]) -> str:
    from benchmarks.environment import environment_markdown

    A = analyse(run_df, kd)
    L: list[str] = ["# The paper's simulation (section IV), reproduced", ""]
    computed = int(timings.computed_now.sum()) if len(timings) else 0
    total = int(timings.runs.sum()) if len(timings) else 0
    prov = ("Every run was computed by this invocation." if computed == total else
            f"{computed} of {total} runs were computed by this invocation; the other {total - computed} were read "
            "from `cache/`, where an earlier invocation of the same command (or `--fresh`) had put them (their "
            "times are in Time taken).")
    L += ["Command (from the repository root):", "", "```bash", command, "```", "", prov, "",
          "Everything is seeded (scenario seed = clusterer seed = the row's `seed`), so reruns give the same "
          "numbers, wall times excepted. Runs are cached in `cache/` (git-ignored; `--fresh` recomputes). "
          "Files: `runs.csv` (one row per experiment, parameter value, seed and method), `summary_a.csv`, "
          "`summary_vs_num_sns.csv`, `summary_vs_gamma.csv`, `summary_beta.csv`, `summary_calibrated.csv`, "
          "`clustering_limits.csv`, `timings.csv` and the figures.", ""]

    ok = run_df[run_df.feasible.astype(bool)] if len(run_df) else run_df
    fails = run_df[~run_df.feasible.astype(bool)] if len(run_df) else run_df
    if len(run_df):
        region = ok[ok.method.isin(REGION_METHODS)]
        below = region[region.completion_time < region.t_low - 1e-6]
        pts = run_df.drop_duplicates(["seed", "num_sns", "gamma_g2u_db", "beta_0_db", "clustering", "area_x", "area_y"])
        L += ["## Feasibility, failures and the bound", "",
              f"- {len(run_df)} method rows over {run_df.groupby(['experiment', 'value', 'seed', 'clustering'], dropna=False).ngroups} "
              f"(experiment, value, seed) points; {len(pts)} distinct instances.",
              f"- Plans accepted by the verifier: {len(ok)}; failures (PlanningError or any other error): "
              f"**{len(fails)}**. Every plan of every method on every seed and sweep point passed the verifier: "
              f"**{'yes' if len(fails) == 0 else 'NO'}**.",
              f"- T_low certified on every instance: **{'yes' if run_df.certified.all() else 'NO'}**; every tour "
              f"proven optimal: **{'yes' if run_df.tours_optimal.all() else 'NO'}**.",
              f"- T_low <= every region-assignment plan (CSTP, PMTP): **{'yes' if len(below) == 0 else 'NO'}** "
              f"({len(below)} exceptions). TTP assigns jointly (one UAV serves every region), so T_low does not "
              "bound it.", ""]
        if len(fails):
            L += ["| experiment | value | seed | clustering | method | reason |",
                  "| --- | --- | --- | --- | --- | --- |"]
            for _, r in fails.iterrows():
                L.append(f"| {r.experiment} | {r.value} | {r.seed} | {r.clustering} | {r.method} | {str(r.error)[:300]} |")
            L.append("")

    comp = comparison(A)
    if comp:
        L += ["## The paper's numbers beside ours", "",
              "Ours: means (+- standard deviation) over seeds 0-19. The paper gives one scenario for Fig. 2 and does "
              "not say how many it averaged for Fig. 3. Reductions and gaps are ratios of the means.", ""]
        L += comp + [""]
        L += causes(A)

    if len(timings):
        L += ["## Time taken", "",
              "Per experiment: the runs it needs (a run shared with an earlier experiment is counted there), the "
              "sum of their compute times (scenario to verified plans, as measured when each was made) and the wall "
              "time of the invocations that computed them, with `--workers` processes on this 2-core machine, "
              "which other jobs shared at the time.", ""]
        L += _md_table(timings, [("experiment", "experiment", None), ("runs", "distinct runs", 0),
                                 ("compute_s", "compute (s)", 0), ("wall_s", "wall (s)", 0),
                                 ("wall_now_s", "wall of this invocation (s)", 0),
                                 ("load_avg", "1-min load average after computing", 1)])
        L += ["", f"Total: compute {_f(timings.compute_s.sum(), 0)} s, wall {_f(timings.wall_s.sum(), 0)} s. "
              "The load average counts our own workers too (2 of it with `--workers 2`); where it is higher, "
              "other jobs shared the cores and every time above is longer than on an idle machine "
              "(n/a: not recorded for runs made before this column existed).", ""]

    for key, head in (("a_kmeans", "## (a) 8 km x 8 km, 1000 SNs, the paper's parameters, `kmeans` (Algorithm 1 as written)"),
                      ("a_balanced", "## (a) the same with `balanced` (size-capped) clusters")):
        if key in A:
            L += [head, "", "beta_0 = -40 dB. `T_2nd / T_low`: the second-largest per-UAV term of eq. (28) over the "
                  "largest.", ""]
            L += _seed_table_lines(A[key])
    if "kmeans" in fig_times:
        ft = fig_times["kmeans"]
        L += ["![Fig. 2, seed 0](fig2_seed0.png)", "",
              f"`fig2_seed0.png` (Fig. 2 of the paper): seed 0, `kmeans`, beta_0 = -40 dB: clusters and regions; TTP "
              f"{_f(ft['ttp'])} s, CSTP {_f(ft['cstp'])} s, PMTP {_f(ft['pmtp'])} s.", ""]
    if "b" in A:
        L += ["## (b) Completion time against the number of SNs", ""]
        L += _sweep_lines(A["b"], "N", 0, "8 km x 8 km, beta_0 = -40 dB, `kmeans`.", "vs_num_sns.png")
    if "c" in A:
        L += ["## (c) Completion time against gamma_G2U_th", ""]
        L += _sweep_lines(A["c"], "gamma_G2U_th (dB)", 1, "8 km x 8 km, 1000 SNs, beta_0 = -40 dB, `kmeans`.",
                          "vs_gamma.png")
    if "beta" in A:
        w = A["beta"]
        n = int(w.runs.max())
        L += ["## beta_0", "",
              f"8 km x 8 km, 1000 SNs, the paper's other parameters, seeds 0-{n - 1} at each value. `T_2nd / T_low` "
              "as above; hover: the total hover time of all CPs.", ""]
        L += _md_table(w, [("clustering", "clustering", None), ("value", "beta_0 (dB)", 1), ("r_g2u", "r_G2U (m)", 0),
                           ("r_u2u", "r_U2U (m)", 0), ("r_u2b", "r_U2B (m)", 0), ("reach3", "reach of 3 UAVs (m)", 0),
                           ("K_mean", "K mean", 1), ("K_min", "K min", 0), ("K_max", "K max", 0),
                           ("M_mean", "M mean", 2), ("M2", "M=2", 0), ("M3", "M=3", 0), ("M4", "M=4", 0),
                           ("hover_total", "hover (s)", 0),
                           ("ttp_mean", "TTP (s)", 1), ("cstp_mean", "CSTP (s)", 1), ("pmtp_mean", "PMTP (s)", 1),
                           ("t_low_mean", "T_low (s)", 1), ("pmtp_vs_ttp_pct", "PMTP below TTP (%)", 1),
                           ("pmtp_vs_cstp_pct", "PMTP below CSTP (%)", 1), ("pmtp_gap_pct", "PMTP over T_low (%)", 1),
                           ("second_over_t_low_pct", "T_2nd / T_low (%)", 0)])
        L.append("")
    if "cal_b" in A:
        cb = A["cal_beta"]
        L += [f"## Calibrated: beta_0 = {_f(cb, 1)} dB", ""]
        for key, head in (("cal_balanced", "`balanced`"), ("cal_kmeans", "`kmeans`")):
            if key in A:
                L += [f"### 1000 SNs, {head}", ""]
                L += _seed_table_lines(A[key])
        if "calibrated" in fig_times:
            ft = fig_times["calibrated"]
            png = figures["calibrated"]
            L += [f"![Fig. 2 at the calibrated beta_0]({png})", "",
                  f"`{png}`: seed 0, `balanced`, beta_0 = {_f(cb, 1)} dB: TTP {_f(ft['ttp'])} s, CSTP "
                  f"{_f(ft['cstp'])} s, PMTP {_f(ft['pmtp'])} s.", ""]
        L += [f"### Against the number of SNs, `balanced`, beta_0 = {_f(cb, 1)} dB", ""]
        L += _sweep_lines(A["cal_b"], "N", 0, f"8 km x 8 km, beta_0 = {_f(cb, 1)} dB, `balanced`.",
                          "vs_num_sns_calibrated.png")
    L += ["## Machine and versions", "", environment_markdown(), ""]
    return "\n".join(L)


# --------------------------------------------------------------------- main


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reproduce", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default %(default)s)")
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per point (default 20)")
    ap.add_argument("--beta-seeds", type=int, default=5, help="seeds per beta_0 value (default 5, at most --seeds)")
    ap.add_argument("--experiments", default=",".join(EXPERIMENTS),
                    help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--quick", action="store_true", help="a look, not the results: 2 seeds (and 2 per beta_0)")
    ap.add_argument("--fresh", action="store_true", help="ignore the run cache (recompute and overwrite it)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.beta_seeds = 2, 2
    args.experiments = [e.strip() for e in args.experiments.split(",") if e.strip()]
    for e in args.experiments:
        if e not in EXPERIMENTS:
            ap.error(f"unknown experiment {e!r}; known: {', '.join(EXPERIMENTS)}")
    if args.seeds < 1 or args.beta_seeds < 1 or args.workers < 1:
        ap.error("--seeds, --beta-seeds and --workers must be >= 1")
    return args


def _load_walls(path: Path) -> tuple[dict[str, float], dict[str, float]]:
    """Per-run wall seconds and the 1-minute load average when they were made (older files: walls only)."""
    try:
        blob = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}, {}
    if "wall" not in blob:
        return {k: float(v) for k, v in blob.items()}, {}
    return ({k: float(v) for k, v in blob["wall"].items()}, {k: float(v) for k, v in blob.get("load", {}).items()})


def _loadavg() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover
        return math.nan


def main(argv: Sequence[str] | None = None, *, base: dict[str, Any] | None = None,
         grids: dict[str, Sequence[Any]] | None = None) -> pd.DataFrame:
    """Run the experiments and write every output under ``--out``; returns the per-run rows.

    ``base`` (parameter overrides under every run, e.g. a smaller area) and
    ``grids`` (replacement sweep values) are for tests and quick looks; the
    README's command line records them when used.
    """
    args = _parse(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    cache = out / "cache"
    gi = out / ".gitignore"
    if not gi.exists():
        gi.write_text("cache/\n")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    # wall time spent computing each run, kept beside the cache so that a resumed command still reports it
    walls, loads = _load_walls(cache / "walls.json") if not args.fresh else ({}, {})
    all_jobs: list[Job] = []
    results: dict[str, dict[str, Any]] = {}
    secs: dict[str, float] = {}
    trows = []
    for exp in [e for e in EXPERIMENTS if e in args.experiments]:
        jobs = jobs_for(exp, args.seeds, args.beta_seeds, grids)
        keys = list(dict.fromkeys(j.key(base) for j in jobs))
        new_keys = [k for k in keys if k not in results]
        todo = [k for k in new_keys if args.fresh or not (cache / f"{k}.json").exists()]
        log(f"experiment {exp}: {len(keys)} distinct runs, {len(new_keys)} not in an earlier experiment, "
            f"{len(todo)} to compute")
        t0 = time.perf_counter()
        res, sec = run_jobs([j for j in jobs if j.key(base) in set(new_keys)], cache, args.workers, base,
                            args.fresh, log)
        wall = time.perf_counter() - t0
        results.update(res)
        secs.update(sec)
        load = _loadavg()
        for k in todo:  # this invocation's wall, shared out by compute time
            tot = sum(secs[x] for x in todo) or 1.0
            walls[k] = wall * secs[k] / tot
            loads[k] = load
        cache.mkdir(parents=True, exist_ok=True)
        (cache / "walls.json").write_text(json.dumps({"wall": walls, "load": loads}))
        lv = [loads[k] for k in new_keys if k in loads]
        trows.append({"experiment": exp, "runs": len(new_keys), "computed_now": len(todo),
                      "compute_s": float(sum(secs[k] for k in new_keys)),
                      "wall_s": float(sum(walls.get(k, math.nan) for k in new_keys)), "wall_now_s": wall,
                      "load_avg": float(np.mean(lv)) if lv else math.nan})
        all_jobs += jobs
        log(f"experiment {exp}: {wall:.1f} s wall")
    timings = pd.DataFrame(trows)

    run_df = rows_for(all_jobs, results, base)
    kd = kdiag_rows(all_jobs, results, base)
    run_df.to_csv(out / "runs.csv", index=False)
    timings.to_csv(out / "timings.csv", index=False)
    if len(kd):
        kd.to_csv(out / "clustering_limits.csv", index=False)
    A = analyse(run_df, kd)
    if "a_kmeans" in A or "a_balanced" in A:
        a = run_df[run_df.experiment.isin(["a", "clustering"])]
        summarise(a, ["experiment", "clustering", "beta_0_db"]).to_csv(out / "summary_a.csv", index=False)
    for name, file in (("b", "summary_vs_num_sns.csv"), ("c", "summary_vs_gamma.csv"), ("beta", "summary_beta.csv"),
                       ("cal_b", "summary_calibrated.csv")):
        if name in A:
            A[name].to_csv(out / file, index=False)

    fig_times: dict[str, dict[str, float]] = {}
    figures: dict[str, str] = {}
    if not args.no_figures:
        if "b" in A:
            plot_sweep(A["b"], "value", "number of SNs", out / "vs_num_sns.png",
                       f"8 km x 8 km, beta_0 = -40 dB, kmeans, {int(A['b'].runs.max())} seeds, 95 % CI (t)")
        if "c" in A:
            plot_sweep(A["c"], "value", "gamma_G2U_th (dB)", out / "vs_gamma.png",
                       f"1000 SNs, beta_0 = -40 dB, kmeans, {int(A['c'].runs.max())} seeds, 95 % CI (t)")
        if "cal_b" in A:
            plot_sweep(A["cal_b"], "value", "number of SNs", out / "vs_num_sns_calibrated.png",
                       f"8 km x 8 km, beta_0 = {CALIBRATED_BETA:g} dB, balanced, {int(A['cal_b'].runs.max())} seeds, "
                       "95 % CI (t)")
        if "a" in args.experiments:
            kw = dict(base or {})
            kw["clustering"] = "kmeans"
            fig_times["kmeans"] = fig2(ScenarioParams(**kw), 0, out / "fig2_seed0.png")
        if "calibrated" in args.experiments:
            kw = dict(base or {})
            kw.update(beta_0_db=CALIBRATED_BETA, clustering="balanced")
            figures["calibrated"] = f"fig2_seed0_beta{CALIBRATED_BETA:g}_balanced.png"
            fig_times["calibrated"] = fig2(ScenarioParams(**kw), 0, out / figures["calibrated"])

    command = " ".join(["python -m benchmarks.reproduce", *(argv or [])])
    if base or grids:
        command += f"   # called as main(..., base={base!r}, grids={grids!r})"
    text = write_report(out, run_df, kd, timings, command, fig_times, figures)
    (out / "README.md").write_text(text)
    log(f"wrote {out}/README.md")
    return run_df


if __name__ == "__main__":
    main(sys.argv[1:])
