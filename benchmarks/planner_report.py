"""The P1 planner against PMTP and against the certified references (``results/planner/``).

From the rows of ``benchmarks/configs/planner.toml`` (labels ``pmtp``, ``t_low``,
``p1-joint``, ``p1-region``), per instance: PMTP's and each P1 run's completion
time, the relative change ``(T_p1 - T_pmtp) / T_pmtp`` (negative: the P1 plan is
shorter), the P1 run's wall time, its first verified plan (completion time and
wall time) and how often its best plan improved. Means cover every instance of
a set; a P1 task without a plan (failed, killed) counts at PMTP's time, since
the planner's start is PMTP's plan, and is counted in ``no_plan``.

On the gap-table instances, optionally: the P1 runs against the best verified
plan of each problem from other results (the time-indexed MILP's region plans
of ``results/p1_vs_p2``, the stage MILP's of ``results/bench/gaps``) and the
proven P2 optima (stage MILP at zero gap) of the same assignment.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.report import PROVEN_GAP, load_results, md_table, row_json, script_main

__all__ = ["planner_table", "set_means", "reference_table", "write_planner_report"]

P1_LABELS = ("p1-joint", "p1-region")  # the labels compared with the gap tables' references


def p1_labels(df: pd.DataFrame) -> list[str]:
    """The labels of the P1 planner's runs (method ``p1``), those of :data:`P1_LABELS` first."""
    labels = list(dict.fromkeys(df.loc[df["method"] == "p1", "label"])) if "method" in df else list(P1_LABELS)
    return sorted(labels, key=lambda label: (label not in P1_LABELS, label))


def planner_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per instance: PMTP, ``T_low`` and every P1 label's time, change against PMTP and run facts."""
    base = df.groupby("instance", sort=False).agg(family=("family", "first"), K=("K", "first"),
                                                   M=("M", "first")).reset_index()
    pick = lambda label, col: df[df["label"] == label].groupby("instance")[col].min()  # noqa: E731
    base["pmtp"] = base["instance"].map(pick("pmtp", "completion_time"))
    base["t_low"] = base["instance"].map(pick("t_low", "lower_bound"))
    for label in p1_labels(df):
        d = df[df["label"] == label].drop_duplicates("instance").set_index("instance")
        if d.empty:
            continue
        t = base["instance"].map(d["completion_time"])
        base[f"{label}_ran"] = base["instance"].isin(d.index)
        base[f"{label}_no_plan"] = t.isna() & base[f"{label}_ran"]
        base[label] = t.fillna(base["pmtp"])
        base[f"{label}_change"] = (base[label] - base["pmtp"]) / base["pmtp"]
        base[f"{label}_wall_s"] = base["instance"].map(d["wall_s"])
        base[f"{label}_load"] = base["instance"].map(d["load_1m"]) if "load_1m" in d else np.nan
        extras = {k: row_json(v) for k, v in d["extra"].items()} if "extra" in d else {}
        base[f"{label}_first_s"] = base["instance"].map(
            {k: (e.get("first_plan") or {}).get("wall_s") for k, e in extras.items()})
        base[f"{label}_first_T"] = base["instance"].map(
            {k: (e.get("first_plan") or {}).get("completion_time") for k, e in extras.items()})
        base[f"{label}_improvements"] = base["instance"].map({k: e.get("improvements") for k, e in extras.items()})
        base[f"{label}_iterations"] = base["instance"].map({k: e.get("iterations") for k, e in extras.items()})
    return base.sort_values(["family", "K", "instance"], ignore_index=True)


def set_means(tab: pd.DataFrame, sets: dict[str, list[str]]) -> pd.DataFrame:
    """Per set of families: instances, mean times, mean change, worst change, tasks without a plan, the largest
    wall time to a first plan. Only instances on which every label has run, PMTP with a plan, enter (a run still
    going has not reached the others); ``not_run`` counts the rest of the set, and the report says so. ``T_low``'s
    mean is given only where every instance has one."""
    rows = []
    labels = [c[:-4] for c in tab.columns if c.endswith("_ran")]
    for name, fams in sets.items():
        in_set = tab["family"].isin(fams)
        present = [label for label in labels if tab.loc[in_set, f"{label}_ran"].any()]  # run on this set at all
        ran = np.logical_and.reduce([tab[f"{label}_ran"] for label in present] + [tab["pmtp"].notna()])
        t = tab[in_set & ran]
        if t.empty:
            continue
        row = {"set": name, "instances": len(t), "not_run": int((in_set & ~ran).sum()),
               "pmtp": t["pmtp"].mean(), "t_low": t["t_low"].mean() if t["t_low"].notna().all() else None}
        for label in present:
            row |= {label: t[label].mean(), f"{label}_change": t[f"{label}_change"].mean(),
                    f"{label}_worst": t[f"{label}_change"].max(), f"{label}_best": t[f"{label}_change"].min(),
                    f"{label}_no_plan": int(t[f"{label}_no_plan"].sum()),
                    f"{label}_first_max_s": t[f"{label}_first_s"].max(),
                    f"{label}_above_pmtp": int((t[label] > t["pmtp"] * (1 + 1e-9)).sum())}
        rows.append(row)
    return pd.DataFrame(rows)


def reference_table(tab: pd.DataFrame, gaps: pd.DataFrame | None, p1_vs_p2: pd.DataFrame | None) -> pd.DataFrame:
    """The P1 runs on the gap-table instances against the best verified plans and the proven P2 optima.

    ``time_milp_region`` is the best verified p1-region plan of the time-indexed MILP (``p1_vs_p2``'s
    ``best_T`` over its grid steps); ``p2_region_opt`` and ``p2_joint_opt`` the stage MILP's upper bound where it
    is proven (gap at most :data:`benchmarks.report.PROVEN_GAP`); ``region_best_plan`` the best verified region
    plan of the other methods (PMTP, the stage MILP, the time-indexed MILP) and ``joint_best_plan`` that or the
    joint stage MILP's plan, whichever is shorter. ``*_vs_best`` is the P1 run against it (negative: the P1
    plan is shorter than every other one).
    """
    out = tab[tab["instance"].isin(gaps["instance"].unique())].copy() if gaps is not None else tab.iloc[:0].copy()
    if out.empty:
        return out

    def proven(label: str) -> pd.Series:
        d = gaps[(gaps["label"] == label) & (gaps["gap"] <= PROVEN_GAP)]
        return d.groupby("instance")["upper_bound"].min()

    def plans(label: str) -> pd.Series:
        d = gaps[gaps["label"] == label]
        return d.groupby("instance")["upper_bound"].min()

    out["p2_region_opt"] = out["instance"].map(proven("milp-region"))
    out["p2_joint_opt"] = out["instance"].map(proven("milp-joint"))
    out["p2_region_plan"] = out["instance"].map(plans("milp-region"))
    out["p2_joint_plan"] = out["instance"].map(plans("milp-joint"))
    if p1_vs_p2 is not None and not p1_vs_p2.empty:
        out["time_milp_region"] = out["instance"].map(p1_vs_p2.groupby("instance")["best_T"].min())
    else:
        out["time_milp_region"] = np.nan
    out["region_best_plan"] = out[["time_milp_region", "p2_region_plan", "pmtp"]].min(axis=1)
    out["joint_best_plan"] = out[["region_best_plan", "p2_joint_plan"]].min(axis=1)
    for label, best in (("p1-region", "region_best_plan"), ("p1-joint", "joint_best_plan")):
        if label in out:
            out[f"{label}_vs_best"] = (out[label] - out[best]) / out[best]
    if "p1-region" in out:
        out["p1-region_vs_p2_opt"] = (out["p1-region"] - out["p2_region_opt"]) / out["p2_region_opt"]
    if "p1-joint" in out:
        out["p1-joint_vs_p2_opt"] = (out["p1-joint"] - out["p2_joint_opt"]) / out["p2_joint_opt"]
    return out


def write_planner_report(df: pd.DataFrame, out: Path, sets: dict[str, list[str]], gaps: pd.DataFrame | None = None,
                         p1_vs_p2: pd.DataFrame | None = None, command: str = "") -> Path:
    """``planner.md``, ``planner.csv`` and ``references.csv`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    tab = planner_table(df)
    tab.to_csv(out / "planner.csv", index=False)
    means = set_means(tab, sets)
    lines = ["# The P1 planner against PMTP", "", f"Made by `{command}`." if command else "", "",
             "Completion times in seconds of verified plans; change = (T_p1 - T_pmtp) / T_pmtp (negative: shorter). "
             "Means cover every instance of the set on which every method ran (`not run yet` counts the others: "
             "a run still going, or PMTP without a plan); a P1 task without a plan counts at PMTP's time "
             "(`no plan`).", "", "## Means", ""]
    cols = [("set", "set", None), ("instances", "instances", None), ("not_run", "not run yet", None),
            ("pmtp", "PMTP", 1), ("t_low", "T_low", 1)]
    for label in p1_labels(df):
        if label in means:
            cols += [(label, label, 1), (f"{label}_change", "mean change", 1, True),
                     (f"{label}_best", "best", 1, True), (f"{label}_worst", "worst", 1, True),
                     (f"{label}_above_pmtp", "above PMTP", None), (f"{label}_no_plan", "no plan", None),
                     (f"{label}_first_max_s", "first plan, max s", 2)]
    lines += md_table(means, cols) if not means.empty else ["(no rows)"]
    lines += ["", "## Per instance", ""]
    cols = [("instance", "instance", None), ("K", "K", None), ("M", "M", None), ("pmtp", "PMTP", 1),
            ("t_low", "T_low", 1)]
    for label in p1_labels(df):
        if label in tab:
            cols += [(label, label, 1), (f"{label}_change", "change", 1, True),
                     (f"{label}_first_s", "first s", 2), (f"{label}_improvements", "impr.", None),
                     (f"{label}_iterations", "iter.", None), (f"{label}_load", "load", 1)]
    for name, fams in sets.items():
        t = tab[tab["family"].isin(fams)]
        if not t.empty:
            lines += [f"### {name}", ""] + md_table(t, cols) + [""]
    ref = reference_table(tab, gaps, p1_vs_p2)
    if not ref.empty:
        ref.to_csv(out / "references.csv", index=False)
        lines += ["## Against the best verified plans and the proven P2 optima (gap-table instances)", "",
                  "`time-milp region`: the best verified plan of the time-indexed MILP of P1 (region) over its grid "
                  "steps (`results/p1_vs_p2`, K <= 6); `P2 opt`: the stage MILP's optimum where proven "
                  "(`results/bench/gaps`); `vs best`: the P1 run against the best verified plan of its problem by any "
                  "other method here (region: PMTP, the stage MILP, the time-indexed MILP; joint: those or the joint "
                  "stage MILP), negative where the P1 plan is shorter than all of them.", ""]
        lines += md_table(ref, [("instance", "instance", None), ("pmtp", "PMTP", 1),
                                ("time_milp_region", "time-milp region", 1), ("p2_region_opt", "P2 region opt", 1),
                                ("p1-region", "p1-region", 1), ("p1-region_vs_best", "vs best", 2, True),
                                ("p1-region_vs_p2_opt", "vs P2 opt", 2, True), ("p2_joint_opt", "P2 joint opt", 1),
                                ("p1-joint", "p1-joint", 1), ("p1-joint_vs_best", "vs best", 2, True),
                                ("p1-joint_vs_p2_opt", "vs P2 opt", 2, True)])
        within = {label: int((ref[f"{label}_vs_best"] <= 0.01 + 1e-12).sum()) for label in P1_LABELS
                  if f"{label}_vs_best" in ref}
        at_opt = {label: (int((ref[f"{label}_vs_p2_opt"] <= 1e-9).sum()), int(ref[f"{label}_vs_p2_opt"].notna().sum()))
                  for label in P1_LABELS if f"{label}_vs_p2_opt" in ref}
        lines += ["", "Within 1 % of (or below) the best verified plan of its problem by the other methods: "
                  + ", ".join(f"{k} {v} of {len(ref)}" for k, v in within.items())
                  + "; at or below the proven P2 optimum of its assignment: "
                  + ", ".join(f"{k} {a} of {n}" for k, (a, n) in at_opt.items()) + ".", ""]
    (out / "planner.md").write_text("\n".join(lines).replace("\n\n\n", "\n\n") + "\n")
    return out / "planner.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.planner_report", description=__doc__.split("\n")[0])
    ap.add_argument("results", help="results folder of planner.toml (its results.parquet)")
    ap.add_argument("--out", required=True, help="folder for planner.md, planner.csv and references.csv")
    ap.add_argument("--gaps", help="results folder of gaps.toml (proven P2 optima, stage-MILP plans)")
    ap.add_argument("--p1-vs-p2", dest="p1_vs_p2", help="p1_vs_p2.csv (the time-indexed MILP's region plans)")
    a = ap.parse_args(argv)
    df = load_results(a.results)
    sets = {"paper scale, Algorithm 1 at -40 dB (seeds 0-19)": ["kmeans-40dB", "kmeans-40dB-more"],
            "paper scale, balanced clusters at -38.5 dB (seeds 0-19)": ["balanced-38.5dB", "balanced-38.5dB-more"],
            "paper scale, all 40": ["kmeans-40dB", "kmeans-40dB-more", "balanced-38.5dB", "balanced-38.5dB-more"],
            "gap tables: generated (K 4-12, M 2-3)": ["generated"], "gap tables: 3 km scenarios": ["scenario-3km"]}
    cmd = "python -m benchmarks.planner_report " + " ".join(argv if argv is not None else sys.argv[1:])
    path = write_planner_report(df, Path(a.out), sets, load_results(a.gaps) if a.gaps else None,
                                pd.read_csv(a.p1_vs_p2) if a.p1_vs_p2 else None, command=cmd)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(script_main(main, "python -m benchmarks.planner_report"))
