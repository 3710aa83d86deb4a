"""The paper's comparison from the runner's rows: per-run tables, summaries, analysis and figures.

:mod:`benchmarks.reproduce` runs the experiments through the runner; this
module only reads the rows (``results.parquet`` of ``OUT/bench``):

- :func:`runs_frame`: one row per (experiment, parameter value, seed, method),
  the columns of ``runs.csv``: the planner's row (completion, hover and flight
  time, margins, stages, its own facts from ``extra``) beside its instance's
  facts (``instance_facts``: radii, Algorithm 1's stats, the farthest CP, the
  total hover) and T_low's row (``extra`` of ``bound``: T_low and its per-UAV
  terms);
- :func:`limits_frame`: the ``clustering-limits`` rows (``clustering_limits.csv``);
- :func:`timings_frame`: what each experiment cost, from the rows' times;
- :func:`summarise`, :func:`wide`, :func:`per_seed_table`, :func:`analyse`:
  the numbers the report states, with 95 % t-intervals from
  :func:`benchmarks.report.ci95`;
- :func:`write_outputs`: the CSVs, the figures (through
  :func:`benchmarks.report.plot_lines`) and ``README.md``
  (:mod:`benchmarks.paper_report`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.reproduce import CALIBRATED_BETA, METHODS, REGION_METHODS, Job, canonical_params
from benchmarks.report import ci95, plot_lines

__all__ = ["runs_frame", "limits_frame", "timings_frame", "summarise", "wide", "per_seed_table", "point_summary",
           "region_area_shares", "analyse", "fig2", "write_outputs"]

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


def _num(row: dict[str, Any] | None, key: str) -> float:
    """A number of a row (the store keeps columns it does not know, such as ``hover_time``, as text)."""
    v = None if row is None else row.get(key)
    if v is None or v is pd.NA:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _json(x: Any) -> dict[str, Any]:
    if x is None or x is pd.NA or (isinstance(x, float) and math.isnan(x)):
        return {}
    return json.loads(x)


def _by_scenario(results: pd.DataFrame) -> dict[tuple[str, int, str], dict[str, Any]]:
    """Rows by (canonical scenario parameters, seed, method)."""
    from seamless.scenario import params_from_dict

    out: dict[tuple[str, int, str], dict[str, Any]] = {}
    for r in results.to_dict("records"):
        recipe = json.loads(r["recipe"])
        params = json.dumps(canonical_params(params_from_dict(recipe["params"])), sort_keys=True)
        out[(params, int(recipe["seed"]), r["method"])] = r
    return out


def _facts(bound: dict[str, Any] | None, planner: dict[str, Any] | None) -> dict[str, Any]:
    """The instance's facts of one run, from its rows (the bound's, else a planner's)."""
    row = bound or planner or {}
    inst = _json(row.get("instance_facts"))
    stats = inst.get("cluster_stats", {})
    f: dict[str, Any] = {
        "K": row.get("K"), "M": row.get("M"), "r_g2u": inst.get("r_g2u"), "r_u2u": inst.get("r_u2u"),
        "r_u2b": inst.get("r_u2b"), "k_rounds": stats.get("k_rounds"), "n_max": stats.get("n_max"),
        "n_min": stats.get("n_min"), "d_max": stats.get("d_max"), "farthest_cp": inst.get("farthest_cp"),
        "hover_total": inst.get("hover_total"),
    }
    ext = _json(bound.get("extra")) if bound is not None and bound.get("status") == "ok" else {}
    per = ext.get("per_uav", [])
    if per:
        slow = int(ext["slowest_uav"])
        t_m = [u["t_tsp"] for u in per]
        second = sorted(t_m, reverse=True)
        f.update(t_low=ext["t_low"], certified=bool(ext["certified"]), tours_optimal=bool(ext["tours_optimal"]),
                 slowest_uav=slow, t_m_second=second[1] if len(second) > 1 else 0.0,
                 t_low_hover=per[slow]["hover"], t_low_flight=per[slow]["tour_lower_bound"] / float(inst["v_max"]),
                 bound_s=_num(bound, "wall_s"), t_m=" ".join(f"{x:.3f}" for x in t_m),
                 cps_per_uav=" ".join(str(u["num_cps"]) for u in per),
                 hover_m=" ".join(f"{u['hover']:.3f}" for u in per))
    else:
        f.update(t_low=math.nan, certified=False, tours_optimal=False, slowest_uav=None, t_m_second=math.nan,
                 t_low_hover=math.nan, t_low_flight=math.nan, bound_s=_num(bound, "wall_s"),
                 t_m="", cps_per_uav="", hover_m="")
    return f


def runs_frame(jobs: Iterable[Job], results: pd.DataFrame, base: dict[str, Any] | None = None) -> pd.DataFrame:
    """One row per (experiment, parameter value, seed, method) of the ``run`` jobs (module docstring)."""
    rows_of = _by_scenario(results)
    rows = []
    for job in jobs:
        if job.kind != "run":
            continue
        params, seed = job.scenario(base)
        bound = rows_of.get((params, seed, "bound"))
        p = job.params(base)
        for m in METHODS:
            r = rows_of.get((params, seed, m))
            facts = _facts(bound, r)
            ok = r is not None and r.get("status") == "ok" and pd.notna(r.get("completion_time"))
            margins = _json(r.get("margins")) if ok else {}
            rows.append({
                "experiment": job.experiment, "param": job.param, "value": job.value, "seed": job.seed,
                "clustering": p.clustering, "num_sns": p.num_sns, "gamma_g2u_db": p.gamma_g2u_db,
                "beta_0_db": p.beta_0_db, "area_x": p.area_x, "area_y": p.area_y, "method": m,
                "completion_time": _num(r, "completion_time") if ok else math.nan,
                "hover_time": _num(r, "hover_time") if ok else math.nan,
                "flight_time": _num(r, "flight_time") if ok else math.nan,
                "wall_s": _num(r, "wall_s"),
                "feasible": bool(ok),
                "error": "" if ok else ("no row: the task has not run" if r is None else str(r.get("error") or "")),
                **facts,
                "margin_u2b": margins.get("u2b"), "margin_u2u": margins.get("u2u"),
                "margin_d_safe": margins.get("d_safe"),
                "num_stages": int(_num(r, "num_stages")) if ok and not math.isnan(_num(r, "num_stages")) else None,
                **{f"info_{k}": v for k, v in _info_summary(_json(r.get("extra")) if ok else {}).items()},
                "key": None if r is None else r["key"],
            })
    df = pd.DataFrame(rows)
    if len(df):
        df["gap_to_t_low_pct"] = 100.0 * (df.completion_time - df.t_low) / df.t_low
        df.loc[~df.method.isin(REGION_METHODS), "gap_to_t_low_pct"] = math.nan
        df = df[[c for c in df.columns if c != "key"] + ["key"]]
    return df


def limits_frame(jobs: Iterable[Job], results: pd.DataFrame, base: dict[str, Any] | None = None) -> pd.DataFrame:
    """One row per ``limits`` job: the K of Algorithm 1 with both limits, the capacity alone, the radius alone."""
    rows_of = _by_scenario(results)
    rows = []
    for job in jobs:
        if job.kind != "limits":
            continue
        r = rows_of.get((*job.scenario(base), "clustering-limits"))
        if r is None or r.get("status") != "ok":
            continue
        rows.append({"clustering": job.params(base).clustering, "seed": job.seed, **_json(r["extra"])})
    return pd.DataFrame(rows)


def timings_frame(jobs: Sequence[Job], results: pd.DataFrame, base: dict[str, Any] | None,
                  ran_now: set[str], wall_now_s: float) -> pd.DataFrame:
    """Per experiment: the tasks it needs that no earlier experiment needed, and what they cost.

    ``method_s`` sums the methods' own wall times, ``task_s`` the tasks' (with
    building the instance in the worker, once per worker and scenario);
    ``computed_now`` counts the tasks this invocation ran (``ran_now`` keys).
    """
    rows_of = _by_scenario(results)
    seen: set[str] = set()
    out = []
    for exp in dict.fromkeys(j.experiment for j in jobs):
        keys: list[str] = []
        for j in (j for j in jobs if j.experiment == exp):
            params, seed = j.scenario(base)
            for m in (("bound", *METHODS) if j.kind == "run" else ("clustering-limits",)):
                r = rows_of.get((params, seed, m))
                if r is not None and r["key"] not in seen:
                    seen.add(r["key"])
                    keys.append(r["key"])
        d = results[results["key"].isin(keys)]
        out.append({"experiment": exp, "scenarios": int(d["instance"].nunique()), "tasks": len(keys),
                    "computed_now": sum(k in ran_now for k in keys), "method_s": float(d["wall_s"].sum()),
                    "task_s": float(d["task_wall_s"].sum()),
                    "load_median": float(pd.to_numeric(d["load_1m"], errors="coerce").median()) if len(d) else math.nan})
    t = pd.DataFrame(out)
    t.attrs["wall_now_s"] = wall_now_s
    if len(results):
        fin = pd.to_datetime(results["finished_utc"], utc=True, errors="coerce")
        start = fin - pd.to_timedelta(results["task_wall_s"].fillna(0.0), unit="s")
        t.attrs["span"] = (str(start.min()), str(fin.max()), float((fin.max() - start.min()).total_seconds()))
    return t


# -- summaries ---------------------------------------------------------------------------------------------
def summarise(df: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Per group and method: runs, failures, mean, std, 95 % t half-width of T; K, M, T_low means."""
    g = df.groupby(list(by) + ["method"], sort=True)
    return g.agg(
        runs=("completion_time", "size"),
        failures=("feasible", lambda s: int((~s.astype(bool)).sum())),
        mean=("completion_time", "mean"), std=("completion_time", "std"),
        ci95=("completion_time", ci95),
        hover_mean=("hover_time", "mean"), flight_mean=("flight_time", "mean"),
        wall_mean=("wall_s", "mean"),
        K_mean=("K", "mean"), M_mean=("M", "mean"),
        t_low_mean=("t_low", "mean"), t_low_std=("t_low", "std"), t_low_ci95=("t_low", ci95),
        gap_pct_mean=("gap_to_t_low_pct", "mean"),
    ).reset_index()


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


def _beta_frame(d: pd.DataFrame) -> pd.DataFrame:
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
    return w


def _gap_bins(run_df: pd.DataFrame, A: dict[str, Any]) -> None:
    """PMTP's excess over T_low against how evenly the two busiest regions are loaded."""
    p = run_df[(run_df.method == "pmtp") & run_df.feasible.astype(bool)].copy()
    p = p[p.experiment != "c"]  # c repeats b's point and changes K far more than the load shares
    if not len(p):
        return
    p = p.drop_duplicates(["seed", "num_sns", "gamma_g2u_db", "beta_0_db", "clustering"])
    p["second_pct"] = 100 * p.t_m_second / p.t_low
    p["extra_hover"] = p.hover_time - p.t_low_hover
    p["extra_flight"] = p.flight_time - p.t_low_flight
    p["bin"] = pd.cut(p.second_pct, [0, 50, 65, 80, 90, 101], right=False)
    A["gap_bins"] = p.groupby("bin", observed=True).agg(
        runs=("gap_to_t_low_pct", "size"), gap=("gap_to_t_low_pct", "mean"),
        gap_max=("gap_to_t_low_pct", "max"), extra_hover=("extra_hover", "mean"),
        extra_flight=("extra_flight", "mean")).reset_index()
    A["gap_corr"] = float(p[["gap_to_t_low_pct", "second_pct"]].corr().iloc[0, 1])
    A["gap_runs"] = len(p)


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
        A["cal_b"] = wide(cal[cal.param == "num_sns"], ["value"])
    for exp in ("b", "c"):
        if (e == exp).any():
            A[exp] = wide(run_df[e == exp], ["value"])
    if (e == "beta").any():
        A["beta"] = _beta_frame(run_df[e == "beta"])
    if len(kd):
        A["kd"] = kd.groupby("clustering").agg(
            seeds=("seed", "size"), K=("K", "mean"), Kc=("K_capacity_only", "mean"),
            Kc_min=("K_capacity_only", "min"), Kc_max=("K_capacity_only", "max"),
            Kr=("K_radius_only", "mean"), Kr_min=("K_radius_only", "min"), Kr_max=("K_radius_only", "max"),
            dcap=("d_max_capacity_only", "mean"), r=("r_g2u", "first")).reset_index()
    _gap_bins(run_df, A)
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
        far = a.drop_duplicates("seed")
        A["a_far_M4"] = (float(far[far.M >= 4].farthest_cp.min()), float(far[far.M >= 4].farthest_cp.max())) \
            if (far.M >= 4).any() else (math.nan, math.nan)
    if len(cal):
        r = cal.iloc[0]
        A["cal_radii"] = (float(r.r_g2u), float(r.r_u2u), float(r.r_u2b))
        A["cal_area_shares"] = region_area_shares(float(r.r_u2b), float(r.r_u2u), float(r.area_x), float(r.area_y))
        cb = cal[(cal.param == "num_sns") & (cal.value == 1000)]
        A["cal_cstp_flight"] = float(cb[cb.method == "cstp"].flight_time.mean())
        A["cal_ttp_flight"] = float(cb[cb.method == "ttp"].flight_time.mean())
        A["cal_hover_total"] = float(cb[cb.method == "ttp"].hover_time.mean())
        g = cal[(cal.param == "num_sns") & (cal.method == "pmtp")]
        A["cal_tight_seeds"] = {float(v): (int((d.gap_to_t_low_pct <= 0.1).sum()), len(d)) for v, d in g.groupby("value")}
    if "a_kmeans" in A and "a_balanced" in A:
        j = A["a_kmeans"].merge(A["a_balanced"], on="seed", suffixes=("_k", "_b"))
        A["same_K_seeds"] = int((j.K_k == j.K_b).sum())
    return A


# -- figures -----------------------------------------------------------------------------------------------
#: The paper's methods and T_low in every sweep figure: one fixed style each (T_low dashed, no marker).
SWEEP_STYLES = {"TTP": {"color": "tab:blue", "marker": "o", "linestyle": "-"},
                "CSTP": {"color": "tab:orange", "marker": "s", "linestyle": "-."},
                "PMTP": {"color": "tab:green", "marker": "^", "linestyle": "-"},
                "T_low (eq. 28)": {"color": "black", "marker": "", "linestyle": "--"}}


def plot_sweep(w: pd.DataFrame, xlabel: str, path: Path, title: str) -> None:
    """TTP, CSTP, PMTP and T_low against the swept value (a :func:`wide` frame), means with 95 % bands."""
    long = []
    for m, lab in (("ttp", "TTP"), ("cstp", "CSTP"), ("pmtp", "PMTP"), ("t_low", "T_low (eq. 28)")):
        long.append(pd.DataFrame({"value": w["value"], "label": lab, "mean": w[f"{m}_mean"], "ci95": w[f"{m}_ci95"]}))
    plot_lines(pd.concat(long, ignore_index=True), "value", xlabel=xlabel, ylabel="completion time (s)",
               title=title, styles=SWEEP_STYLES, path=path)


def fig2(params, seed: int, path: Path) -> dict[str, float]:
    """Fig. 2 of the paper for one seed: clusters and regions, then TTP, CSTP, PMTP.

    The rows keep no plans, so the three are planned again here (the same
    instance and planners as the runner's tasks); the caller compares their
    completion times with the rows'.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from heuristics.base import run_method
    from seamless.build import build_instance
    from seamless.plotting import plot_plan, plot_scenario, save
    from seamless.scenario import generate_scenario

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


def _fig2_check(run_df: pd.DataFrame, experiment: str, param: str, value, times: dict[str, float]) -> bool:
    d = run_df[(run_df.experiment == experiment) & (run_df.param == param) & (run_df.seed == 0)]
    if value is not None:
        d = d[d.value == value]
    rows = d.set_index("method").completion_time
    return all(m in rows and abs(rows[m] - t) <= 1e-9 * max(1.0, t) for m, t in times.items())


def write_outputs(out: Path, run_df: pd.DataFrame, limits: pd.DataFrame, timings: pd.DataFrame, *, command: str,
                  figures: bool = True, experiments: Sequence[str] = (), base: dict[str, Any] | None = None) -> None:
    """The CSVs, the figures and ``README.md`` of a reproduction in ``out``."""
    from benchmarks.paper_report import readme
    from seamless.scenario import ScenarioParams

    run_df.to_csv(out / "runs.csv", index=False)
    timings.to_csv(out / "timings.csv", index=False)
    if len(limits):
        limits.to_csv(out / "clustering_limits.csv", index=False)
    A = analyse(run_df, limits)
    if "a_kmeans" in A or "a_balanced" in A:
        a = run_df[run_df.experiment.isin(["a", "clustering"])]
        summarise(a, ["experiment", "clustering", "beta_0_db"]).to_csv(out / "summary_a.csv", index=False)
    for name, file in (("b", "summary_vs_num_sns.csv"), ("c", "summary_vs_gamma.csv"), ("beta", "summary_beta.csv"),
                       ("cal_b", "summary_calibrated.csv")):
        if name in A:
            A[name].to_csv(out / file, index=False)
    fig_times: dict[str, dict[str, float]] = {}
    fig_files: dict[str, str] = {}
    fig_ok: dict[str, bool] = {}
    if figures:
        ci = "95 % CI (t)"
        if "b" in A:
            plot_sweep(A["b"], "number of SNs", out / "vs_num_sns.png",
                       f"8 km x 8 km, beta_0 = -40 dB, kmeans, {int(A['b'].runs.max())} seeds, {ci}")
        if "c" in A:
            plot_sweep(A["c"], "gamma_G2U_th (dB)", out / "vs_gamma.png",
                       f"1000 SNs, beta_0 = -40 dB, kmeans, {int(A['c'].runs.max())} seeds, {ci}")
        if "cal_b" in A:
            plot_sweep(A["cal_b"], "number of SNs", out / "vs_num_sns_calibrated.png",
                       f"8 km x 8 km, beta_0 = {CALIBRATED_BETA:g} dB, balanced, {int(A['cal_b'].runs.max())} "
                       f"seeds, {ci}")
        if "a" in experiments:
            fig_files["kmeans"] = "fig2_seed0.png"
            fig_times["kmeans"] = fig2(ScenarioParams(**(dict(base or {}) | {"clustering": "kmeans"})), 0,
                                       out / fig_files["kmeans"])
            fig_ok["kmeans"] = _fig2_check(run_df, "a", "paper", None, fig_times["kmeans"])
        if "calibrated" in experiments:
            fig_files["calibrated"] = f"fig2_seed0_beta{CALIBRATED_BETA:g}_balanced.png"
            kw = dict(base or {}) | {"beta_0_db": CALIBRATED_BETA, "clustering": "balanced"}
            fig_times["calibrated"] = fig2(ScenarioParams(**kw), 0, out / fig_files["calibrated"])
            num = float(kw.get("num_sns", 1000))
            fig_ok["calibrated"] = _fig2_check(run_df, "calibrated", "num_sns", num, fig_times["calibrated"])
    (out / "README.md").write_text(readme(A, run_df, timings, command, fig_times, fig_files, fig_ok))
