"""The certified gap table of the four problems, from any runs' rows: ``results/bench/scale``'s report.

For every instance and every problem ``P`` of :data:`seamless.method.PROBLEMS`
(docs/model.md section 11) the certified interval ``[L_P, U_P]`` of its
optimum:

- ``L_P``: the largest lower bound proven for ``P`` or for a problem wider
  than ``P`` (a bound of a wider problem bounds every narrower one:
  :func:`seamless.method.bound_holds_for`) among the rows' bounds;
- ``U_P``: the best verified plan of ``P`` or of a problem narrower than ``P``
  (every plan of a narrower problem is a plan of a wider one:
  :func:`seamless.method.plan_counts_for`) among the rows' plans.

A row says which problem its bound bounds and which its plan belongs to
(``bound_problem``, ``plan_problem``); rows made before those columns existed
get them from their method and assignment by the same rule as
:class:`seamless.method.Outcome` (:func:`row_problems`). From the intervals:
PMTP's certified excess over each problem's optimum, ``[(T - U) / U, (T - L) / L]``;
the price of synchronised stages for each assignment,
``[max(0, L_p2 - U_p1), U_p2 - L_p1] / U_p2``; the price of the region division for
each model, ``[max(0, L_region - U_joint), U_region - L_joint] / U_region``; and
the means over every instance of the set, as intervals (the mean of the lower
ends, the mean of the upper ends), never over a selection.

Several results folders may be pooled (``--also``): the rows of one instance
are the rows with the same instance name and the same recipe; the instances are
those of the first folder.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.report import fmt, load_results, md_table, row_json, row_setting, script_main
from seamless.method import PROBLEMS, bound_holds_for, plan_counts_for

__all__ = ["row_problems", "problem_intervals", "excess", "prices", "interval_means", "ingredients", "bound_sets",
           "write_scale_report"]

STAGE_PLANNERS = ("pmtp", "cstp", "refine")  # their plans are region stage plans


def _assignment(r) -> str:
    a = row_setting(r, "assignment")
    return a if a in ("region", "joint") else "region"


def row_problems(r) -> tuple[str | None, str | None]:
    """``(plan_problem, bound_problem)`` of one row: its own columns, else the method's rule."""
    plan = r.get("plan_problem") if isinstance(r.get("plan_problem"), str) else None
    bound = r.get("bound_problem") if isinstance(r.get("bound_problem"), str) else None
    method, a = r["method"], _assignment(r)
    if plan is None and pd.notna(r.get("completion_time")):
        plan = {"pmtp": "p2-region", "cstp": "p2-region", "refine": "p2-region", "ttp": "p1-joint",
                "stage-milp": f"p2-{a}", "minlp": f"p2-{a}", "time-milp": f"p1-{a}", "p1": f"p1-{a}"}.get(method)
    if bound is None and pd.notna(r.get("lower_bound")):
        bound = {"bound": "p1-region", "stage-milp": f"p2-{a}", "minlp": f"p2-{a}",
                 "time-milp": "p1-region" if a == "region" else None}.get(method)
    return plan, bound


def _pool(frames: list[pd.DataFrame]) -> pd.DataFrame:
    df = pd.concat(frames, ignore_index=True)
    recipes = df.groupby("instance")["recipe"].nunique()
    clash = recipes[recipes > 1]
    if len(clash):
        raise ValueError(f"instances named alike but made differently in the pooled runs: {list(clash.index)[:5]}")
    return df


def problem_intervals(df: pd.DataFrame) -> pd.DataFrame:
    """Per instance and problem: ``L``, where it comes from, ``U``, where it comes from, and the gap."""
    probs = [row_problems(r) for _, r in df.iterrows()]
    df = df.assign(plan_p=[p for p, _ in probs], bound_p=[b for _, b in probs])
    rows = []
    for inst, d in df.groupby("instance", sort=True):
        base = {"instance": inst, "family": d["family"].iloc[0], "K": d["K"].iloc[0], "M": d["M"].iloc[0]}
        for P in PROBLEMS:
            lows = d[d["bound_p"].map(lambda b: isinstance(b, str) and bound_holds_for(b, P))]
            lows = lows[lows["lower_bound"].notna() & np.isfinite(lows["lower_bound"])]
            ups = d[d["plan_p"].map(lambda p: isinstance(p, str) and plan_counts_for(p, P))]
            ups = ups[ups["completion_time"].notna()]
            lo = lows.loc[lows["lower_bound"].idxmax()] if len(lows) else None
            up = ups.loc[ups["completion_time"].idxmin()] if len(ups) else None
            L = None if lo is None else float(lo["lower_bound"])
            U = None if up is None else float(up["completion_time"])
            rows.append(base | {"problem": P, "L": L, "L_from": None if lo is None else lo["label"],
                                "U": U, "U_from": None if up is None else up["label"],
                                "gap": None if L is None or U is None else max(0.0, (U - L) / U)})
    return pd.DataFrame(rows)


def excess(iv: pd.DataFrame, df: pd.DataFrame, label: str = "pmtp") -> pd.DataFrame:
    """``label``'s certified excess over each problem's optimum: ``[(T - U) / U, (T - L) / L]`` per instance."""
    t = df[df["label"] == label].groupby("instance")["completion_time"].min()
    out = iv.assign(T=iv["instance"].map(t))
    out["excess_lo"] = (out["T"] - out["U"]) / out["U"]
    out["excess_hi"] = (out["T"] - out["L"]) / out["L"]
    return out


def prices(iv: pd.DataFrame) -> pd.DataFrame:
    """Per instance: the price of stages (per assignment) and of the region division (per model), as intervals."""
    w = iv.pivot(index="instance", columns="problem", values=["L", "U"])
    rows = []
    for inst in w.index:
        L = {P: w.loc[inst, ("L", P)] for P in PROBLEMS}
        U = {P: w.loc[inst, ("U", P)] for P in PROBLEMS}
        row = {"instance": inst}
        pairs = {"stages_joint": ("p2-joint", "p1-joint"), "stages_region": ("p2-region", "p1-region"),
                 "region_p1": ("p1-region", "p1-joint"), "region_p2": ("p2-region", "p2-joint")}
        for name, (simple, free) in pairs.items():
            u_s, l_s, u_f, l_f = U[simple], L[simple], U[free], L[free]
            ok = all(x is not None and not (isinstance(x, float) and math.isnan(x)) for x in (u_s, u_f))
            lo = max(0.0, l_s - u_f) / u_s if ok and l_s is not None and not math.isnan(l_s) else (0.0 if ok else None)
            hi = (u_s - l_f) / u_s if ok and l_f is not None and not math.isnan(l_f) else None
            row[f"{name}_lo"], row[f"{name}_hi"] = lo, hi
        rows.append(row)
    return pd.DataFrame(rows)


def interval_means(values_lo: pd.Series, values_hi: pd.Series) -> tuple[float | None, float | None, int, int]:
    """Mean of the lower ends and of the upper ends over every instance; ``None`` for an end some instance lacks."""
    n = len(values_lo)
    lo = None if values_lo.isna().any() or n == 0 else float(values_lo.mean())
    hi = None if values_hi.isna().any() or n == 0 else float(values_hi.mean())
    return lo, hi, int((values_lo.notna() & values_hi.notna()).sum()), n


def ingredients(df: pd.DataFrame) -> pd.DataFrame:
    """What each ingredient of the ``problem-bound`` rows gave, alone: per label and ingredient, the instances,
    how many proved a value, its mean value and wall time, and on how many it was the largest (the bound)."""
    rows = []
    for _, r in df[df["method"] == "problem-bound"].iterrows():
        parts = row_json(r.get("extra")).get("parts") or []
        proven = [p["value"] for p in parts if p.get("proven") and p.get("value") is not None]
        top = max(proven) if proven else None
        for p in parts:
            rows.append({"label": r["label"], "instance": r["instance"], "ingredient": p["name"],
                         "value": p.get("value") if p.get("proven") else None, "wall_s": p.get("wall_s"),
                         "largest": top is not None and p.get("proven") and p.get("value") == top})
    if not rows:
        return pd.DataFrame(columns=["label", "ingredient", "instances", "proven", "mean", "mean_wall_s", "largest"])
    d = pd.DataFrame(rows)
    return d.groupby(["label", "ingredient"], sort=False).agg(
        instances=("instance", "nunique"), proven=("value", lambda v: int(v.notna().sum())),
        mean=("value", lambda v: float(v.mean()) if v.notna().all() else None),
        mean_wall_s=("wall_s", "mean"), largest=("largest", "sum")).reset_index()


def bound_sets(df: pd.DataFrame) -> dict[str, set]:
    """Per problem: the instances with a ``problem-bound`` row for it or a wider problem (certified or not)."""
    out: dict[str, set] = {P: set() for P in PROBLEMS}
    for _, r in df[df["method"] == "problem-bound"].iterrows():
        asked = row_setting(r, "problem")
        for P in PROBLEMS:
            if isinstance(asked, str) and bound_holds_for(asked, P):
                out[P].add(r["instance"])
    return out


def _gap_summary(title: str, sets: dict[str, pd.DataFrame], targets: dict[str, float]) -> list[str]:
    lines = ["", title, ""]
    summary = []
    for P, d in sets.items():
        g = d["gap"]
        summary.append({"problem": P, "instances": len(d), "with interval": int(g.notna().sum()),
                        "mean gap": float(g.mean()) if g.notna().all() and len(g) else None,
                        "max gap": float(g.max()) if g.notna().any() else None, "target": targets.get(P)})
    lines += md_table(pd.DataFrame(summary), [
        ("problem", "problem", None), ("instances", "instances", None), ("with interval", "with an interval", None),
        ("mean gap", "mean gap", 2, True), ("max gap", "largest gap", 2, True), ("target", "target (mean)", 0, True)])
    for P, tgt in targets.items():
        if P not in sets:
            continue
        g = sets[P]["gap"]
        if len(g) and g.notna().all():
            lines.append(f"- {P}: mean certified gap {_pct(g.mean())} over {len(g)} instances against the target "
                         f"{_pct(tgt)}: **{'met' if g.mean() <= tgt else 'missed'}**.")
        else:
            lines.append(f"- {P}: {int(g.notna().sum())} of {len(g)} instances have an interval: "
                         "the target cannot be judged on this set.")
    return lines


def _pct(x) -> str:
    return fmt(x, 2, pct=True)


def write_scale_report(out: str | Path, frames: list[pd.DataFrame], *, command: str = "",
                       targets: dict[str, float] | None = None) -> Path:
    """``OUT/scale.md`` and ``OUT/intervals.csv`` from the pooled rows."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df = _pool(frames)
    iv = problem_intervals(df)
    iv.to_csv(out / "intervals.csv", index=False)
    ex = excess(iv, df)
    pr = prices(iv)
    targets = targets or {"p2-region": 0.03, "p1-joint": 0.15}
    lines = ["# Certified intervals of the four problems", ""]
    if command:
        lines += [f"Commands: `{command}`", ""]
    fams = sorted(df["family"].dropna().unique())
    lines += [f"{iv['instance'].nunique()} instances ({', '.join(fams)}); {len(df)} rows. For every instance and "
              "problem: `L`, the largest bound proven for it or a wider problem; `U`, the best verified plan of it "
              "or a narrower one; gap `(U - L) / U` (docs/model.md section 11). Means are over every instance of "
              "the set; where an instance has no interval for a problem the mean is `n/a` and the count says how "
              "many have one.", ""]
    tasks = df.groupby("label")["status"].value_counts().unstack(fill_value=0)
    lines += ["## What ran", ""]
    lines += md_table(tasks.reset_index(), [("label", "label", None)] + [(c, c, None) for c in tasks.columns])
    sets = {P: iv[iv["problem"] == P] for P in PROBLEMS}
    lines += _gap_summary(f"## Gap per problem: means over all {iv['instance'].nunique()} instances", sets, targets)
    ran = bound_sets(df)
    if any(ran.values()):
        sets = {P: iv[(iv["problem"] == P) & iv["instance"].isin(ran[P])] for P in PROBLEMS if ran[P]}
        lines += _gap_summary("## Gap per problem: means over the instances where a problem bound for it ran "
                              "(`seamless bound --problem`, by the config's design, not by outcome)", sets, targets)
    ing = ingredients(df)
    if not ing.empty:
        lines += ["", "## What each bound ingredient gives alone", "",
                  "From the `problem-bound` rows: each ingredient's proven value (a solver stopped at its limit "
                  "gives its dual bound), its mean over the instances where every run proved one, its wall time, "
                  "and on how many instances it was the largest, i.e. the bound.", ""]
        lines += md_table(ing, [("label", "label", None), ("ingredient", "ingredient", None),
                                ("instances", "instances", None), ("proven", "proven", None),
                                ("mean", "mean value (s)", 1), ("mean_wall_s", "mean wall (s)", 1),
                                ("largest", "largest on", None)])
    lines += ["", "## PMTP's certified excess over each problem's optimum", "",
              "`[(T - U) / U, (T - L) / L]`, mean of each end over every instance.", ""]
    exr = []
    for P in PROBLEMS:
        d = ex[ex["problem"] == P]
        lo, hi, n_ok, n = interval_means(d["excess_lo"], d["excess_hi"])
        row = {"problem": P, "lo": lo, "hi": hi, "n": f"{n_ok} of {n}"}
        if ran.get(P):
            d = d[d["instance"].isin(ran[P])]
            lo, hi, n_ok, n = interval_means(d["excess_lo"], d["excess_hi"])
            row |= {"b_lo": lo, "b_hi": hi, "b_n": f"{n_ok} of {n}"}
        exr.append(row)
    cols = [("problem", "problem", None), ("lo", "mean lower end", 2, True), ("hi", "mean upper end", 2, True),
            ("n", "instances with both", None)]
    if any(ran.values()):
        cols += [("b_lo", "where its bounds ran: lower end", 2, True), ("b_hi", "upper end", 2, True),
                 ("b_n", "instances with both", None)]
    lines += md_table(pd.DataFrame(exr), cols)
    lines += ["", "## Prices of the simplifications", "",
              "The price of synchronised stages, `[max(0, L_p2 - U_p1), U_p2 - L_p1] / U_p2`, per assignment; the "
              "price of the region division, `[max(0, L_region - U_joint), U_region - L_joint] / U_region`, per "
              "model; means of each end over every instance.", ""]
    prow = []
    for name, text in (("stages_joint", "stages, joint"), ("stages_region", "stages, region"),
                       ("region_p1", "region division, P1"), ("region_p2", "region division, P2")):
        lo, hi, n_ok, n = interval_means(pr[f"{name}_lo"], pr[f"{name}_hi"])
        prow.append({"price": text, "lo": lo, "hi": hi, "n": f"{n_ok} of {n}"})
    lines += md_table(pd.DataFrame(prow), [("price", "price", None), ("lo", "mean lower end", 2, True),
                                           ("hi", "mean upper end", 2, True), ("n", "instances with both ends", None)])
    lines += ["", "## Per instance", ""]
    wide = iv.pivot(index="instance", columns="problem", values=["L", "U", "gap"])
    per = []
    for inst in wide.index:
        r = {"instance": inst, "K": iv.loc[iv["instance"] == inst, "K"].iloc[0],
             "M": iv.loc[iv["instance"] == inst, "M"].iloc[0],
             "PMTP": ex.loc[(ex["instance"] == inst), "T"].iloc[0]}
        for P in PROBLEMS:
            L, U, g = wide.loc[inst, ("L", P)], wide.loc[inst, ("U", P)], wide.loc[inst, ("gap", P)]
            r[P] = f"[{fmt(L, 1)}, {fmt(U, 1)}] {_pct(g)}"
        per.append(r)
    lines += md_table(pd.DataFrame(per), [("instance", "instance", None), ("K", "K", None), ("M", "M", None),
                                          ("PMTP", "PMTP (s)", 1)] + [(P, f"{P}: [L, U] gap", None) for P in PROBLEMS])
    lines += ["", "Where each end comes from is in `intervals.csv` (`L_from`, `U_from`: the row's label).", ""]
    (out / "scale.md").write_text("\n".join(lines) + "\n")
    return out / "scale.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.scale_report", description=__doc__.split("\n")[0])
    ap.add_argument("results", help="results folder (its results.parquet)")
    ap.add_argument("--also", nargs="*", default=[],
                    help="other results folders whose rows of the first folder's instances are pooled")
    ap.add_argument("--out", help="where scale.md and intervals.csv go (default: the first folder)")
    a = ap.parse_args(argv)
    first = load_results(a.results)
    frames = [first] + [f[f["instance"].isin(first["instance"])] for f in map(load_results, a.also)]
    cmd = f"python -m benchmarks.scale_report {a.results}" + (f" --also {' '.join(a.also)}" if a.also else "")
    print(write_scale_report(a.out or a.results, frames, command=cmd))
    return 0


if __name__ == "__main__":
    raise SystemExit(script_main(main, "python -m benchmarks.scale_report"))
