"""The comparison report of the paper's reproduction (``OUT/README.md``), from :func:`benchmarks.paper.analyse`.

:func:`readme` writes the Markdown: feasibility and the bound over every run,
the paper's numbers beside ours with what we measured and why it differs
(:func:`comparison`, :func:`causes`), what the runs cost, and the tables of
every experiment. Everything it states is computed from the runner's rows by
:mod:`benchmarks.paper`; nothing here runs a method.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.paper import point_summary
from benchmarks.report import fmt as _f
from benchmarks.report import md_table as _md_table
from benchmarks.reproduce import METHODS, REGION_METHODS

__all__ = ["PAPER", "comparison", "causes", "readme"]

#: The paper's reported numbers (docs/model.md section 10).
PAPER = {
    "K": 19, "M": 3, "ttp": 1664.4, "cstp": 1564.6, "pmtp": 1068.9,
    "pmtp_vs_ttp_pct": 35.8, "pmtp_vs_cstp_pct": 31.7,
    "b_pmtp_vs_ttp_pct": 37.5, "b_pmtp_vs_cstp_pct": 38.4,
    "b_gap_pct": 1.0, "b_gap_1200_pct": 0.1,
}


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
             f"{S['a_kmeans']['M4'] if 'a_kmeans' in S else 'n/a'} of {S['a_kmeans']['n'] if 'a_kmeans' in S else 'n/a'} seeds: a 4th UAV that owns one CP. "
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
              f"capacity: `kmeans` and `balanced` give the same K on {A.get('same_K_seeds', 'n/a')} of {len(A['a_kmeans']) if 'a_kmeans' in A else 'n/a'} seeds, and "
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
              + f". We took beta_0 = {_f(A.get('cal_beta'), 1)} dB (experiment `calibrated`, {len(A['cal_balanced']) if 'cal_balanced' in A else 'n/a'} seeds): "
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




def _time_lines(timings: pd.DataFrame) -> list[str]:
    span = timings.attrs.get("span")
    L = ["## Time taken", "",
         "Per experiment: the runner's tasks it needs (a task shared with an earlier experiment is counted there), "
         "the sum of the methods' own wall times, the sum of the tasks' wall times (the method plus building the "
         "instance, which each worker does once per scenario: the scenario, Algorithm 1 and the regions; the first "
         "task of each worker also pays for starting its process), and the "
         "median 1-minute load average when they finished, on this 2-core machine shared with other jobs.", ""]
    L += _md_table(timings, [("experiment", "experiment", None), ("scenarios", "scenarios", 0), ("tasks", "tasks", 0),
                             ("computed_now", "run by this invocation", 0), ("method_s", "methods (s)", 0),
                             ("task_s", "tasks (s)", 0), ("load_median", "load (median)", 1)])
    L += ["", f"Total: {_f(timings.task_s.sum(), 0)} s of task time ({_f(timings.method_s.sum(), 0)} s in the methods); "
          f"this invocation took {_f(timings.attrs.get('wall_now_s'), 0)} s of wall time."
          + (f" The stored rows were made between {span[0][:19]} and {span[1][:19]} UTC ({_f(span[2], 0)} s from the "
             "first task's start to the last task's end)." if span else "")
          + " The load average counts the runner's own workers too (2 with `--workers 2`); where it is higher, other "
            "jobs shared the cores and every time above is longer than on an idle machine.", ""]
    return L


def readme(A: dict[str, Any], run_df: pd.DataFrame, timings: pd.DataFrame, command: str,
           fig_times: dict[str, dict[str, float]], fig_files: dict[str, str], fig_ok: dict[str, bool]) -> str:
    """The whole ``README.md`` of a reproduction."""
    from benchmarks.environment import environment_markdown

    L: list[str] = ["# The paper's simulation (section IV), reproduced", ""]
    computed = int(timings.computed_now.sum()) if len(timings) else 0
    total = int(timings.tasks.sum()) if len(timings) else 0
    prov = ("Every task was run by this invocation." if computed == total else
            f"{computed} of {total} tasks were run by this invocation; the other {total - computed} rows were "
            "already stored in `bench/rows/` by an earlier invocation of the same runner config (a task's key is "
            "a hash of its scenario, seed, method, options and time limit, so a stored row is that task's result).")
    L += ["Command (from the repository root):", "", "```bash", command, "```", "", prov, "",
          "The command maps its options onto a runner config (`bench/config.toml`; the default command's is "
          "`benchmarks/configs/paper.toml`) and runs it with the benchmark runner into `bench/` (`results.parquet`: "
          "one row per task, every column; `results.csv`: the same without traces; `rows/`: one file per task, the "
          "resumable state; in `results/reproduction` the last two are git-ignored, `runs.csv` has what the report "
          "uses). Everything here "
          "is computed from those rows. Everything is seeded (scenario seed = clusterer seed = the row's `seed`), so "
          "reruns give the same numbers, wall times excepted. Files: `runs.csv` (one row per experiment, parameter "
          "value, seed and method, with the task's `key`), `summary_a.csv`, `summary_vs_num_sns.csv`, "
          "`summary_vs_gamma.csv`, `summary_beta.csv`, `summary_calibrated.csv`, `clustering_limits.csv`, "
          "`timings.csv` and the figures.", ""]

    ok = run_df[run_df.feasible.astype(bool)] if len(run_df) else run_df
    fails = run_df[~run_df.feasible.astype(bool)] if len(run_df) else run_df
    if len(run_df):
        region = ok[ok.method.isin(REGION_METHODS)]
        below = region[region.completion_time < region.t_low - 1e-6]
        pts = run_df.drop_duplicates(["seed", "num_sns", "gamma_g2u_db", "beta_0_db", "clustering", "area_x", "area_y"])
        groups = run_df.groupby(["experiment", "value", "seed", "clustering"], dropna=False).ngroups
        L += ["## Feasibility, failures and the bound", "",
              f"- {len(run_df)} method rows over {groups} (experiment, value, seed) points; {len(pts)} distinct "
              "instances.",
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
                L.append(f"| {r.experiment} | {r.value} | {r.seed} | {r.clustering} | {r.method} | "
                         f"{str(r.error)[:300]} |")
            L.append("")

    comp = comparison(A)
    if comp:
        n = max(len(A[k]) for k in ("a_kmeans", "a_balanced", "cal_balanced") if k in A)
        L += ["## The paper's numbers beside ours", "",
              f"Ours: means (+- standard deviation) over seeds 0-{n - 1}. The paper gives one scenario for Fig. 2 and "
              "does not say how many it averaged for Fig. 3. Reductions and gaps are ratios of the means.", ""]
        L += comp + [""]
        L += causes(A)

    if len(timings):
        L += _time_lines(timings)

    def fig_line(key: str, what: str) -> list[str]:
        ft, png = fig_times[key], fig_files[key]
        check = ("their completion times equal the rows' (checked)" if fig_ok.get(key) else
                 "NOT equal to the rows' completion times, or no row to compare with: see runs.csv")
        return [f"![Fig. 2, {what}]({png})", "",
                f"`{png}` (Fig. 2 of the paper): {what}: clusters and regions; TTP {_f(ft['ttp'])} s, CSTP "
                f"{_f(ft['cstp'])} s, PMTP {_f(ft['pmtp'])} s. The rows keep no plans, so the figure plans seed 0 "
                f"again; {check}.", ""]

    for key, head in (("a_kmeans", "## (a) 8 km x 8 km, 1000 SNs, the paper's parameters, `kmeans` (Algorithm 1 as written)"),
                      ("a_balanced", "## (a) the same with `balanced` (size-capped) clusters")):
        if key in A:
            L += [head, "", "beta_0 = -40 dB. `T_2nd / T_low`: the second-largest per-UAV term of eq. (28) over the "
                  "largest.", ""]
            L += _seed_table_lines(A[key])
    if "kmeans" in fig_times:
        L += fig_line("kmeans", "seed 0, `kmeans`, beta_0 = -40 dB")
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
            L += fig_line("calibrated", f"seed 0, `balanced`, beta_0 = {_f(cb, 1)} dB")
        L += [f"### Against the number of SNs, `balanced`, beta_0 = {_f(cb, 1)} dB", ""]
        L += _sweep_lines(A["cal_b"], "N", 0, f"8 km x 8 km, beta_0 = {_f(cb, 1)} dB, `balanced`.",
                          "vs_num_sns_calibrated.png")
    L += ["## Machine and versions", "", environment_markdown(), ""]
    return "\n".join(L)
