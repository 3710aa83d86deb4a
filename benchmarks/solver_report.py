"""MILP solvers side by side on the same models: the report over a run of ``configs/solvers.toml``.

A *model* is one instance and one model of it (the stage MILP's lower or upper
variant in one assignment, or the time-indexed MILP): the part of a label
before ``/``. Each task solved one model with one solver (the part after
``/``; the row's ``extra.runs[0].solver`` says which), so every number here is
that one solve's, read from the row's record of it (``extra.runs``):

- :func:`solver_runs`: one row per task: status in the solvers' common
  vocabulary, proven optimum or not, objective, dual bound, the solve's time
  and the overhead outside it (export to the solver, loading the solution
  back), its incumbent/bound trace, and the verifier's verdict on the plan read
  back from its incumbent;
- :func:`solver_summary`: per solver, models solved, shifted geometric mean of
  the solve time (time-outs at the limit), PAR-2, mean primal integral;
- :func:`agreement`: every proven optimum against every other solver's bound
  and incumbent on the same model (to ``1e-6`` relative, as
  ``benchmarks/cross_check.py``); a disagreement is a finding, reported with
  the model and how to write its file (``benchmarks/model_library.py``);
- :func:`overhead_check`: the overhead against the solve time wherever the
  solve took 10 s or more (the target is at most 10 %);
- :func:`write_solver_report`: all of it as ``solvers.md`` with a performance
  profile and the bound and incumbent over time of the hardest model.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.report import md_table, performance_profile, shifted_geomean

__all__ = ["REL_TOL", "solver_runs", "solver_summary", "agreement", "overhead_check", "primal_integrals",
           "write_solver_report"]

REL_TOL = 1e-6  # relative agreement of a proven optimum and another solver's bound or incumbent
SHIFT_S = 10.0  # shift of the shifted geometric mean of solve times


def _first_run(extra) -> dict | None:
    try:
        runs = json.loads(extra).get("runs") or []
    except (TypeError, ValueError):
        return None
    return runs[0] if runs else None


def solver_runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per task whose label is ``MODEL/SOLVER``: what that one solve did.

    A task killed at the runner's hard limit has no run record: it counts as
    a time-out with no objective and no bound.
    """
    rows = []
    for _, r in df.iterrows():
        if not isinstance(r["label"], str) or "/" not in r["label"]:
            continue
        model, solver = r["label"].split("/", 1)
        run = _first_run(r["extra"]) or {}
        limit = float(r["time_limit_s"])
        solve = float(run["wall_s"]) - float(run.get("overhead_s") or 0.0) if "wall_s" in run else limit
        bound = run.get("bound")
        rows.append({
            "instance": r["instance"], "K": r["K"], "M": r["M"], "model": model,
            "solver": run.get("solver", solver), "version": run.get("solver_version"),
            "status": run.get("status", "killed" if r["status"] == "timeout" else r["status"]),
            "proven": bool(run.get("proven_optimal", False)),
            "objective": run.get("objective"), "bound": None if bound in (None, "inf") else float(bound),
            "root_bound": run.get("root_bound"), "nodes": run.get("nodes"),
            "solve_s": min(solve, limit) if not run.get("proven_optimal") else solve,
            "overhead_s": float(run.get("overhead_s") or 0.0), "build_s": float(run.get("build_s") or 0.0),
            "time_limit_s": limit, "plan_verdict": run.get("plan_verdict"),
            "trace": run.get("trace") or [], "key": r["key"],
        })
    out = pd.DataFrame(rows)
    return out.sort_values(["instance", "model", "solver"]).reset_index(drop=True) if len(out) else out


def primal_integrals(runs: pd.DataFrame) -> pd.Series:
    """Berthold's primal integral of every solve (s), against the best objective any solver found on its model.

    The primal gap is 1 without an incumbent, else ``(inc - best) / max(inc, best)``;
    the last incumbent holds to the time limit.
    """
    best = runs.groupby(["instance", "model"])["objective"].transform(lambda s: s.dropna().min() if s.notna().any()
                                                                       else math.nan)
    out = []
    for (_, r), b in zip(runs.iterrows(), best):
        limit = r["time_limit_s"]
        total, last_t, last_gap = 0.0, 0.0, 1.0
        for t, inc, _ in r["trace"]:
            if inc is None:
                continue
            t = min(float(t), limit)
            total += last_gap * (t - last_t)
            last_t = t
            last_gap = (inc - b) / max(inc, b) if b is not None and not math.isnan(b) and max(inc, b) > 0 else 1.0
        out.append(total + last_gap * (limit - last_t))
    return pd.Series(out, index=runs.index, name="primal_integral_s")


def solver_summary(runs: pd.DataFrame, shift: float = SHIFT_S) -> pd.DataFrame:
    """Per solver: models, proven optima, time-outs, shifted geometric mean and PAR-2 of the solve time, primal integral.

    An unsolved model counts at its time limit in the geometric mean and at
    twice the limit in PAR-2.
    """
    pi = primal_integrals(runs)
    rows = []
    for solver, d in runs.groupby("solver", sort=True):
        t = d["solve_s"].where(d["proven"], d["time_limit_s"])
        par2 = d["solve_s"].where(d["proven"], 2 * d["time_limit_s"])
        rows.append({"solver": solver, "version": d["version"].dropna().iloc[0] if d["version"].notna().any() else "",
                     "models": len(d), "proven": int(d["proven"].sum()),
                     "time_limit": int((d["status"].isin(["time_limit", "killed"])).sum()),
                     "sgm_s": shifted_geomean(t, shift), "par2_s": float(par2.mean()),
                     "primal_integral_s": float(pi[d.index].mean())})
    return pd.DataFrame(rows)


def agreement(runs: pd.DataFrame, rel: float = REL_TOL) -> pd.DataFrame:
    """Every (proven optimum, other solver) pair on one model: does the other's bound stay below and its incumbent above?

    ``bound_ok``: the other solver's dual bound is at most the optimum (to
    ``rel``); ``incumbent_ok``: its incumbent, if any, is at least the optimum.
    Where two solvers both proved optimality the two optima must agree, which
    is these two checks both ways.
    """
    rows = []
    for (inst, model), d in runs.groupby(["instance", "model"], sort=True):
        for _, p in d[d["proven"]].iterrows():
            opt = float(p["objective"])
            tol = rel * max(1.0, abs(opt))
            for _, o in d[d["solver"] != p["solver"]].iterrows():
                b, inc = o["bound"], o["objective"]
                rows.append({"instance": inst, "model": model, "proven_by": p["solver"], "optimum": opt,
                             "other": o["solver"], "other_status": o["status"], "other_bound": b,
                             "other_incumbent": inc,
                             "bound_ok": b is None or (isinstance(b, float) and math.isnan(b)) or b <= opt + tol,
                             "incumbent_ok": inc is None or (isinstance(inc, float) and math.isnan(inc))
                             or inc >= opt - tol})
    return pd.DataFrame(rows)


def overhead_check(runs: pd.DataFrame, min_solve_s: float = 10.0) -> pd.DataFrame:
    """Solves of at least ``min_solve_s``: overhead (export, loading back) over solve time, per solver."""
    d = runs[runs["solve_s"] >= min_solve_s]
    if d.empty:
        return pd.DataFrame(columns=["solver", "solves", "max_ratio", "median_ratio", "over_10pct"])
    ratio = d["overhead_s"] / d["solve_s"]
    return (pd.DataFrame({"solver": d["solver"], "ratio": ratio}).groupby("solver")["ratio"]
            .agg(solves="size", max_ratio="max", median_ratio="median",
                 over_10pct=lambda r: int((r > 0.10).sum())).reset_index())


def _plot_profile(runs: pd.DataFrame, path: Path) -> None:
    from benchmarks.figures import plot_profile

    # one "instance" per model; solved = proven optimal ("solver" is no exact method of the report's, so ok is solved)
    frame = runs.assign(label=runs["solver"], status=np.where(runs["proven"], "ok", "timeout"),
                        wall_s=runs["solve_s"], method="solver", gap=0.0, instance=runs["instance"] + "/" + runs["model"])
    prof = performance_profile(frame, "time")
    if not prof.empty:
        plot_profile(prof, "time to a proven optimum, relative to the fastest solver on each model", path)


def _plot_trace(runs: pd.DataFrame, path: Path) -> str | None:
    """Bound and incumbent over time of the model that took the longest on average; its name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.figures import line_styles

    if runs.empty:
        return None
    hard = runs.groupby(["instance", "model"])["solve_s"].mean().idxmax()
    d = runs[(runs["instance"] == hard[0]) & (runs["model"] == hard[1])]
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    styles = line_styles(list(d["solver"]))
    for _, r in d.iterrows():
        tr = r["trace"]
        if not tr:
            continue
        c = styles[r["solver"]]["color"]
        t = [p[0] for p in tr]
        ax.step(t, [p[1] for p in tr], where="post", color=c, ls="-", label=f"{r['solver']} incumbent")
        ax.step(t, [p[2] for p in tr], where="post", color=c, ls="--", label=f"{r['solver']} bound")
    ax.set_xlabel("seconds into the solve")
    ax.set_ylabel("objective of the model (s)")
    ax.set_title(f"{hard[0]}, {hard[1]}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return f"{hard[0]} {hard[1]}"


def write_solver_report(out: str | Path, df: pd.DataFrame | None = None, *, command: str = "") -> Path:
    """``OUT/solvers.md``, ``OUT/solver_runs.csv``, the profile and the trace figure, from ``OUT/results.parquet``."""
    out = Path(out)
    if df is None:
        df = pd.read_parquet(out / "results.parquet")
    runs = solver_runs(df)
    lines = ["# MILP solvers side by side", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    if runs.empty:
        (out / "solvers.md").write_text("\n".join(lines + ["No solver-comparison rows (labels MODEL/SOLVER)."]) + "\n")
        return out / "solvers.md"
    runs.drop(columns=["trace"]).to_csv(out / "solver_runs.csv", index=False)
    summ = solver_summary(runs)
    agr = agreement(runs)
    bad = agr[~(agr["bound_ok"] & agr["incumbent_ok"])] if len(agr) else agr
    ovh = overhead_check(runs)
    proven = runs[runs["proven"]]
    lines += [f"{runs['model'].nunique()} model kinds on {runs['instance'].nunique()} instances: "
              f"{runs.groupby(['instance', 'model']).ngroups} models, {len(runs)} solves; one thread each, "
              "relative gap 0 and absolute gap 1e-9 on every solver.", "",
              "## Per solver", "",
              f"Shifted geometric mean of the solve time (shift {SHIFT_S:g} s; unsolved at the limit), PAR-2 "
              "(unsolved at twice the limit) and Berthold's primal integral (against the best objective any "
              "solver found on the model), over every model.", ""]
    lines += md_table(summ, [("solver", "solver", None), ("version", "version", None), ("models", "models", None),
                             ("proven", "proven optimal", None), ("time_limit", "time limit", None),
                             ("sgm_s", "SGM solve (s)", 2), ("par2_s", "PAR-2 (s)", 1),
                             ("primal_integral_s", "primal integral (s)", 2)])
    lines += ["", "## Agreement", "",
              f"Every proven optimum against every other solver's dual bound and incumbent on the same model, to "
              f"{REL_TOL:g} relative: {len(agr)} pairs, **{len(bad)} disagreements**."]
    for _, b in bad.iterrows():
        lines.append(f"- {b['instance']} {b['model']}: {b['proven_by']} proved {b['optimum']:.9g}; {b['other']} "
                     f"({b['other_status']}) bound {b['other_bound']}, incumbent {b['other_incumbent']}. The model "
                     f"file: `python -m benchmarks.model_library --out DIR` (instance {b['instance']}).")
    lines += ["", "The verifier on the plan read back from each proven optimum's incumbent (the lower variant is a "
              "relaxation, so its plans may break a range by up to its polygon's slack; the upper variant's and "
              "the time-indexed model's must pass):", ""]
    for (model, verdict), n in proven.groupby(["model", proven["plan_verdict"].fillna("no plan read back")]).size().items():
        lines.append(f"- {model}: {verdict} ({n})")
    lines += ["", "## Overhead outside the solve", "",
              "Exporting the model to the solver and loading its solution back, over the solve time, where the "
              "solve took 10 s or more (target: at most 10 %):", ""]
    if ovh.empty:
        lines.append("No solve took 10 s or more.")
    else:
        lines += md_table(ovh, [("solver", "solver", None), ("solves", "solves", None),
                                ("max_ratio", "max", 3), ("median_ratio", "median", 3), ("over_10pct", "over 10 %", None)])
    lines += ["", "## Figures", ""]
    _plot_profile(runs, out / "solver_profile.png")
    if (out / "solver_profile.png").exists():
        lines.append("![time profile](solver_profile.png)")
    hard = _plot_trace(runs, out / "solver_trace.png")
    if hard:
        lines += ["", f"Incumbent and bound over time on the model that took longest ({hard}):", "",
                  "![trace](solver_trace.png)"]
    lines += ["", "## Every solve", "", "In `solver_runs.csv` (status, proven, objective, bound, root bound, nodes, "
              "solve and overhead time, the verifier's verdict)."]
    (out / "solvers.md").write_text("\n".join(lines) + "\n")
    return out / "solvers.md"


if __name__ == "__main__":  # python -m benchmarks.solver_report RESULTS_FOLDER
    import sys

    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "results/bench/solvers")
    meta = json.loads((folder / "run.json").read_text()) if (folder / "run.json").exists() else {}
    print(write_solver_report(folder, command=meta.get("command", "")))
