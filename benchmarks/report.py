"""Reports from benchmark results, apart from running them.

Everything here reads a results table (``results.parquet`` of
:mod:`benchmarks.store`) and never runs a method:

- :func:`gap_table`: each instance's certified interval from the reference
  method, and every other method's completion time against it;
- :func:`shifted_geomean`: shifted geometric means of wall times, the shift
  stated; a task that did not finish counts at its time limit;
- :func:`performance_profile`: Dolan-Moré profiles (Dolan and Moré, Math.
  Program. 91, 2002) of time to a proven result, and of plan quality;
- :func:`time_to_target` and :func:`primal_integral`: from the incumbents each
  task reported over time (its trace);
- :func:`sweep_summary`: completion time against a swept scenario parameter,
  with 95 % t-intervals over seeds.

:func:`write_report` writes them all as ``report.md`` with figures beside it.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from benchmarks.figures import line_styles, plot_lines, plot_profile, plot_sweep  # noqa: F401 (part of this API)

__all__ = [
    "load_results", "gap_table", "shifted_geomean", "performance_profile", "time_to_target",
    "primal_integral", "ci95", "sweep_summary", "certified_excess", "excess_means", "problem_of", "line_styles", "plot_lines", "plot_profile", "plot_sweep", "fmt",
    "md_table", "write_report", "HEURISTICS", "EXACT",
]

HEURISTICS = ("pmtp", "ttp", "cstp", "refine")
#: methods that make bounds only, no plans
BOUNDS = ("bound", "problem-bound")
EXACT = ("stage-milp", "minlp", "time-milp")
#: A certified gap at most this is "proven optimal" (as formulations.solve.OPTIMAL_GAP).
PROVEN_GAP = 1e-5


def script_main(main, prog: str) -> int:
    """Run a report script's ``main()``; bad input (a folder without results, instances made differently in
    pooled runs, an output folder that cannot be written) is one line on stderr and exit status 2."""
    from seamless.errors import InputError

    try:
        return main()
    except (InputError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output folder that cannot be made or written
        print(f"{prog}: error: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2


def load_results(path: str | Path) -> pd.DataFrame:
    """The results of a run: a folder (its ``results.parquet``, the rows of its config's tasks; else its
    ``rows/``, as a run still going has them) or a Parquet/CSV file. A folder whose rows are newer than its
    export is said on stderr (``seamless bench-report`` remakes the export)."""
    p = Path(path)
    if not p.exists() or (p.is_dir() and not (p / "results.parquet").exists() and not (p / "rows").is_dir()):
        from seamless.errors import InputError

        raise InputError("results", str(path), "no results here (a folder with results.parquet or rows/, "
                                               "or a Parquet or CSV file)")
    if p.is_dir():
        rows = list((p / "rows").glob("*.parquet"))
        export = p / "results.parquet"
        if not export.exists() and rows:
            from benchmarks.store import ResultStore

            return ResultStore(p).frame().sort_values("key", ignore_index=True)
        if rows and export.exists() and max(r.stat().st_mtime for r in rows) > export.stat().st_mtime:
            print(f"note: {p} has rows newer than its results.parquet; `seamless bench-report {p}` updates it",
                  file=sys.stderr)
        p = export
    return pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)


def _first(s: pd.Series):
    s = s.dropna()
    return s.iloc[0] if len(s) else None


def _per_instance(df: pd.DataFrame, label: str) -> pd.DataFrame:
    """One row per instance for ``label``: the median over repetitions (times), the first for bounds."""
    d = df[df["label"] == label]
    if d.empty:
        return pd.DataFrame(columns=["instance"])
    return d.groupby("instance", sort=False).agg(
        status=("status", "first"), completion_time=("completion_time", "median"),
        lower_bound=("lower_bound", "max"), upper_bound=("upper_bound", "min"), gap=("gap", "min"),
        wall_s=("wall_s", "median"), nodes=("nodes", _first),
    ).reset_index()


#: Planners whose verified plans are region stage plans: plans of p2-region (docs/model.md section 11), so an
#: upper bound on its optimum wherever the reference did not run.
REGION_STAGE_PLANNERS = ("pmtp", "cstp", "refine")


def row_json(raw) -> dict:
    """A row's JSON column (``settings``, ``options``, ``extra``) as a mapping; ``{}`` where it is missing or
    not a JSON object."""
    if not isinstance(raw, str) or not raw:
        return {}
    try:
        value = json.loads(raw)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def row_setting(row, name: str):
    """Option ``name`` of a row as it ran: its recorded ``settings``, else the config's ``options``."""
    for col in ("settings", "options"):
        value = row_json(row.get(col)).get(name)
        if value is not None:
            return value
    return None


def _assignment(df: pd.DataFrame, label: str) -> str:
    """``region`` or ``joint``: the assignment a label ran with (its recorded settings, else its options)."""
    d = df[df["label"] == label]
    for col in ("settings", "options"):
        if col in d:
            for raw in d[col].dropna():
                value = row_json(raw)
                if value:
                    return value.get("assignment", "region")
    return "region"


def certified_excess(t, lower, upper):
    """The excess ``(t - opt) / opt`` of a plan of completion time ``t`` over an optimum known to lie in
    ``[lower, upper]``: it lies in ``[(t - U) / U, (t - L) / L]`` (it falls as the optimum grows)."""
    return (t - upper) / upper, (t - lower) / lower


def gap_table(df: pd.DataFrame, reference: str) -> pd.DataFrame:
    """Per instance: ``T_low``, the certified interval of the reference's problem, every method against it.

    The interval ``[lower, upper]`` is the reference's where it ran
    (``interval_from = reference``); elsewhere, when the reference solves a
    region problem, ``[T_low, best verified plan of a region stage planner]``
    (``interval_from = T_low + plans``; both hold for p2-region with any number
    of stages). ``ref_*`` are the reference's own columns. Columns ``<label>``
    hold completion times (heuristics) or upper bounds (exact methods);
    ``<label>_vs_upper = (t - U) / U`` and ``<label>_vs_lower = (t - L) / L``
    are the ends of the method's certified excess over the optimum
    (:func:`certified_excess`). ``t_low_gap = (U - T_low) / U`` is how far below
    the best plan ``T_low`` lies.
    """
    base = df.groupby("instance", sort=False).agg(family=("family", "first"), K=("K", "first"),
                                                   M=("M", "first")).reset_index()
    ref = _per_instance(df, reference).rename(columns={
        "status": "ref_status", "lower_bound": "ref_lower", "upper_bound": "ref_upper", "gap": "ref_gap",
        "wall_s": "ref_wall_s", "nodes": "ref_nodes"}).drop(columns=["completion_time"])
    out = base.merge(ref, on="instance", how="left")
    bound = _per_instance(df[df["method"] == "bound"], _first(df.loc[df["method"] == "bound", "label"]) or "")
    if not bound.empty:
        out = out.merge(bound[["instance", "lower_bound"]].rename(columns={"lower_bound": "t_low"}),
                        on="instance", how="left")
    has_ref = out["ref_lower"].notna() & out["ref_upper"].notna()
    out["lower"], out["upper"] = out["ref_lower"].where(has_ref), out["ref_upper"].where(has_ref)
    out["interval_from"] = pd.Series(["reference" if h else None for h in has_ref], index=out.index, dtype=object)
    if "t_low" in out and _assignment(df, reference) == "region":
        plans = df[df["method"].isin(REGION_STAGE_PLANNERS)].groupby("instance")["completion_time"].min()
        best = out["instance"].map(plans)
        fill = ~has_ref & out["t_low"].notna() & best.notna()
        out.loc[fill, "lower"], out.loc[fill, "upper"] = out.loc[fill, "t_low"], best[fill]
        out.loc[fill, "interval_from"] = "T_low + plans"
    out["gap"] = ((out["upper"] - out["lower"]) / out["upper"]).clip(lower=0.0)
    if "t_low" in out:
        out["t_low_gap"] = (out["upper"] - out["t_low"]) / out["upper"]
    for label in dict.fromkeys(df["label"]):
        if label == reference or df.loc[df["label"] == label, "method"].iloc[0] in BOUNDS:
            continue
        d = _per_instance(df, label)
        value = d["completion_time"].where(d["completion_time"].notna(), d["upper_bound"])
        part = pd.DataFrame({"instance": d["instance"], label: value, f"{label}_status": d["status"]})
        if df.loc[df["label"] == label, "method"].iloc[0] in EXACT:
            part[f"{label}_lower"] = d["lower_bound"]
        out = out.merge(part, on="instance", how="left")
        out[f"{label}_vs_upper"], out[f"{label}_vs_lower"] = certified_excess(out[label], out["lower"], out["upper"])
    return out


def excess_means(gt: pd.DataFrame, labels: Sequence[str]) -> pd.DataFrame:
    """Per label, over every instance with a certified interval and a plan of the label: the mean and the
    worst of both ends of its certified excess (``[(t - U) / U, (t - L) / L]``), how many instances, how many
    of them the interval closes (gap at most :data:`PROVEN_GAP`), and how many have no plan of the label.

    The mean of the exact excesses lies between the two means: a statement about every instance, not only
    about the ones an exact method happened to prove.
    """
    rows = []
    with_interval = gt["lower"].notna() & gt["upper"].notna()
    for lab in labels:
        if f"{lab}_vs_upper" not in gt:
            continue
        d = gt[with_interval & gt[lab].notna()]
        rows.append({"label": lab, "instances": len(d), "closed": int((d["gap"] <= PROVEN_GAP).sum()),
                     "no_plan": int((with_interval & gt[lab].isna()).sum()),
                     "mean_low": d[f"{lab}_vs_upper"].mean(), "mean_high": d[f"{lab}_vs_lower"].mean(),
                     "worst_low": d[f"{lab}_vs_upper"].max(), "worst_high": d[f"{lab}_vs_lower"].max()})
    if "t_low" in gt:  # how far T_low lies below the optimum: in [(L - T_low) / L, (U - T_low) / U]
        d = gt[with_interval & gt["t_low"].notna()]
        lo, hi = (d["lower"] - d["t_low"]) / d["lower"], (d["upper"] - d["t_low"]) / d["upper"]
        rows.append({"label": "T_low (below)", "instances": len(d), "closed": int((d["gap"] <= PROVEN_GAP).sum()),
                     "no_plan": 0, "mean_low": lo.mean(), "mean_high": hi.mean(), "worst_low": lo.max(),
                     "worst_high": hi.max()})
    return pd.DataFrame(rows)


def interval_agreement(df: pd.DataFrame, reference: str, rel: float = 1e-6) -> pd.DataFrame:
    """Per exact label: where it proved optimality, is its optimum inside ``reference``'s interval?

    The reference's certified interval ``[L, U]`` holds whether or not the
    reference closed it; ``rel`` is the relative slack on both ends.
    """
    ref = _per_instance(df, reference).set_index("instance")
    rows = []
    for label in dict.fromkeys(df.loc[df["method"].isin(EXACT), "label"]):
        if label == reference:
            continue
        d = _per_instance(df, label).set_index("instance")
        both = [i for i in d.index if i in ref.index and d.loc[i, "gap"] <= PROVEN_GAP
                and pd.notna(ref.loc[i, "lower_bound"]) and pd.notna(ref.loc[i, "upper_bound"])]
        t = d.loc[both, "upper_bound"] if both else pd.Series(dtype=float)
        lo = ref.loc[both, "lower_bound"] * (1 - rel) if both else t
        up = ref.loc[both, "upper_bound"] * (1 + rel) if both else t
        rows.append({"label": label, "proven": len(both), "inside": int(((t >= lo) & (t <= up)).sum()),
                     "below": int((t < lo).sum()), "above": int((t > up).sum())})
    return pd.DataFrame(rows)


def shifted_geomean(values: Iterable[float], shift: float) -> float:
    """``exp(mean(log(t + shift))) - shift``; a shift keeps tiny times from dominating."""
    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], dtype=float)
    if v.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def time_summary(df: pd.DataFrame, shift: float) -> pd.DataFrame:
    """Per label: tasks, finished, timeouts, failures, shifted geometric mean and median of wall time.

    A task that timed out or failed counts at its time limit (so a method
    cannot look fast by failing).
    """
    rows = []
    for label, d in df.groupby("label", sort=False):
        t = d["wall_s"].where(d["status"] == "ok", d["time_limit_s"])
        rows.append({"label": label, "method": d["method"].iloc[0], "tasks": len(d),
                     "ok": int((d["status"] == "ok").sum()), "timeout": int((d["status"] == "timeout").sum()),
                     "failed": int((d["status"] == "failed").sum()),
                     "sgm_wall_s": shifted_geomean(t, shift), "median_wall_s": float(t.median())})
    return pd.DataFrame(rows)


def performance_profile(df: pd.DataFrame, measure: str, labels: Sequence[str] | None = None,
                        taus: np.ndarray | None = None) -> pd.DataFrame:
    """Dolan-Moré profile: for each label, the share of instances within ``tau`` of the best.

    ``measure="time"``: wall time of tasks that ended ``ok`` (proven, for the
    exact methods); ``"quality"``: completion time of the verified plan. An
    instance a label did not solve has ratio infinity. Only instances that every
    label was run on, and some label solved, count. Returns columns ``label``, ``tau``, ``share``.
    """
    col = "wall_s" if measure == "time" else "completion_time"
    d = df if labels is None else df[df["label"].isin(labels)]
    if measure == "time":  # solved: finished, and for an exact method with its gap closed
        ok = (d["status"] == "ok") & (~d["method"].isin(EXACT) | (d["gap"] <= PROVEN_GAP))
    else:
        ok = d["completion_time"].notna()
    val = d[col].where(ok).groupby([d["instance"], d["label"]]).median().unstack("label")
    ran = d.groupby(["instance", "label"]).size().unstack("label")
    val = val[ran.notna().all(axis=1)]  # only instances every profiled label was run on
    val = val.dropna(how="all")
    if val.empty:
        return pd.DataFrame(columns=["label", "tau", "share"])
    best = val.min(axis=1)
    ratio = val.div(best.where(best > 0, np.nan), axis=0).where(best > 0, 1.0).fillna(np.inf)
    taus = taus if taus is not None else np.unique(np.concatenate([[1.0], ratio.values[np.isfinite(ratio.values)]]))
    rows = [{"label": lab, "tau": float(tau), "share": float((ratio[lab] <= tau).mean())}
            for lab in ratio.columns for tau in taus]
    return pd.DataFrame(rows)


def _trace(row) -> list[tuple[float, float | None, float | None]]:
    raw = row.get("trace") if isinstance(row, dict) else row["trace"]
    if raw is None or (isinstance(raw, float) and math.isnan(raw)) or raw is pd.NA:
        return []
    return [tuple(e) for e in json.loads(raw)]


def time_to_target(df: pd.DataFrame, target: float) -> pd.DataFrame:
    """Per task: the first time its reported incumbent came within ``target`` of the instance's best.

    The best is the smallest completion time any method's verified plan has
    on the instance. ``NaN`` when the task never got there.
    """
    best = df.groupby("instance")["completion_time"].min()
    rows = []
    for _, r in df.iterrows():
        b = best.get(r["instance"])
        hit = math.nan
        if b is not None and not math.isnan(b):
            for t, inc, _ in _trace(r):
                if inc is not None and inc <= (1 + target) * b:
                    hit = t
                    break
        rows.append({"instance": r["instance"], "label": r["label"], "repetition": r["repetition"],
                     "time_to_target_s": hit})
    return pd.DataFrame(rows)


def primal_integral(df: pd.DataFrame) -> pd.DataFrame:
    """Per task: Berthold's primal integral (s) over its time limit, from its trace.

    The primal gap at time ``t`` is 1 with no incumbent, else
    ``(inc - best) / max(inc, best)`` with ``best`` the instance's best plan;
    the integral runs from 0 to the task's time limit, the last incumbent
    holding to the end. Small is good; a method that never finds a plan scores
    its whole time limit.
    """
    best = df.groupby("instance")["completion_time"].min()
    rows = []
    for _, r in df.iterrows():
        b, limit = best.get(r["instance"]), float(r["time_limit_s"])
        events = [(min(t, limit), inc) for t, inc, _ in _trace(r) if inc is not None]
        total, last_t, last_gap = 0.0, 0.0, 1.0
        for t, inc in events:
            total += last_gap * (t - last_t)
            last_t, last_gap = t, (inc - b) / max(inc, b) if b and not math.isnan(b) else 1.0
        total += last_gap * (limit - last_t)
        rows.append({"instance": r["instance"], "label": r["label"], "repetition": r["repetition"],
                     "primal_integral_s": total})
    return pd.DataFrame(rows)


def ci95(values: Iterable[float]) -> float:
    """Half-width of the 95 % confidence interval of the mean: ``t(0.975, n - 1) s / sqrt(n)``.

    ``s`` is the sample standard deviation of the values that are not NaN,
    ``n`` their number; NaN with fewer than two. The one interval every report
    here uses (sweeps, the paper's comparison).
    """
    from scipy import stats

    v = pd.Series(list(values), dtype="float64").dropna()
    n = len(v)
    if n < 2:
        return math.nan
    return float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))


def sweep_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Completion time against each swept parameter: mean, 95 % t-interval (:func:`ci95`), seeds, per label."""
    d = df[df["sweep_param"].notna() & df["completion_time"].notna()]
    if d.empty:
        return pd.DataFrame(columns=["family", "sweep_param", "sweep_value", "label", "n", "mean", "ci95"])
    # repetitions of a seed are one measurement
    per_seed = d.groupby(["family", "sweep_param", "sweep_value", "label", "instance"])["completion_time"].median()
    g = per_seed.groupby(["family", "sweep_param", "sweep_value", "label"])
    return g.agg(n="count", mean="mean", ci95=ci95).reset_index()


# -- Markdown -------------------------------------------------------------------------------------
def fmt(x, nd: int = 1, pct: bool = False) -> str:
    """A number with ``nd`` decimals (``pct``: a fraction as per cent, ``0.0123 -> 1.23 %``); ``n/a`` for a
    missing value, ``yes``/``NO`` for a truth value; a value that rounds to zero never shows a minus sign."""
    if x is None or x is pd.NA or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "NO"
    try:
        if pd.isna(x):
            return "n/a"
    except (TypeError, ValueError):
        pass
    v = 100 * float(x) if pct else float(x)
    text = f"{v:.{nd}f}"
    if text.startswith("-") and float(text) == 0:
        text = text[1:]
    return f"{text} %" if pct else text


def md_table(df: pd.DataFrame, cols: Sequence[tuple]) -> list[str]:
    """Markdown table lines; ``cols`` are ``(column, heading, decimals[, per cent])``, decimals ``None``: as is."""
    cols = [tuple(c) + (False,) * (4 - len(c)) for c in cols]
    lines = ["| " + " | ".join(h for _, h, _, _ in cols) + " |", "| " + " | ".join("---" for _ in cols) + " |"]
    for _, r in df.iterrows():
        cells = []
        for c, _, nd, pct in cols:
            v = r.get(c)
            missing = v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))
            cells.append(str(v) if nd is None and not pct and not missing and not isinstance(v, (bool, np.bool_))
                         else fmt(v, nd if nd is not None else 2, pct))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


_fmt, _md = fmt, md_table


def _environment_lines(df: pd.DataFrame) -> list[str]:
    env_cols = [c for c in df.columns if c.startswith("env_")]
    out = []
    for c in env_cols:
        vals = sorted({str(v) for v in df[c].dropna()})
        if vals:
            out.append(f"- {c[4:]}: {', '.join(vals)}")
    if "load_1m" in df and df["load_1m"].notna().any():
        load = pd.to_numeric(df["load_1m"], errors="coerce")
        out.append(f"- 1-minute load average when tasks finished: median {load.median():.1f}, max {load.max():.1f} "
                   f"({os.cpu_count()} cores here)")
    stamps = df["finished_utc"].dropna()
    if len(stamps):
        out.append(f"- rows finished between {stamps.min()} and {stamps.max()} (UTC)")
    return out


def problem_of(df: pd.DataFrame, label: str) -> str:
    """The problem a label's method solves (docs/model.md section 11): ``p1-`` for the time-indexed MILP,
    ``p2-`` for the stage formulations (and the heuristics' stage plans), with its assignment."""
    method = df.loc[df["label"] == label, "method"].iloc[0]
    return f"{'p1' if method == 'time-milp' else 'p2'}-{_assignment(df, label)}"


def _interval_cell(lo, hi) -> str:
    if pd.isna(lo) or pd.isna(hi):
        return "n/a"
    a, b = fmt(lo, 2, True), fmt(hi, 2, True)
    return a if a == b else f"{a[:-2]} to {b}"


def _gap_lines(df: pd.DataFrame, reference: str, out: Path) -> list[str]:
    """The gap-table section of ``report.md`` (and ``gap_table.csv``)."""
    gt = gap_table(df, reference)
    others = [lab for lab in dict.fromkeys(df["label"]) if f"{lab}_vs_upper" in gt]
    problem = problem_of(df, reference)
    lines = [f"## Gap table against `{reference}` ({problem})", "",
             f"`[lower, upper]`: the certified interval of the optimum of `{problem}` (docs/model.md section 11): "
             f"`{reference}`'s where it ran" + (", else `[T_low, best verified region stage plan]` (`from`: "
                                                "`T_low + plans`)" if problem.endswith("region") else "")
             + "; `gap` its relative width; `T_low` of eq. (28). Below, every other method's completion time (its "
               "upper bound, for an exact method) and its certified excess over the optimum, "
               "`[(t - upper) / upper, (t - lower) / lower]` (one number where the interval is closed); a negative "
               "excess is a plan of a wider problem (joint assignment, P1) below this problem's optimum.", ""]
    cols = [("instance", "instance", None), ("K", "K", None), ("M", "M", None)]
    if "t_low" in gt:
        cols.append(("t_low", "T_low", 1))
    cols += [("lower", "lower", 1), ("upper", "upper", 1), ("gap", "gap", 3, True), ("interval_from", "from", None),
             ("ref_status", f"{reference} status", None)]
    if "t_low_gap" in gt:
        cols.append(("t_low_gap", "T_low below upper", 2, True))
    lines += md_table(gt, cols) + [""]
    show = gt[["instance"]].copy()
    cols = [("instance", "instance", None)]
    for lab in others:
        show[lab] = gt[lab]
        show[f"{lab}_x"] = [_interval_cell(a, b) for a, b in zip(gt[f"{lab}_vs_upper"], gt[f"{lab}_vs_lower"])]
        cols += [(lab, lab, 1), (f"{lab}_x", "excess", None)]
    lines += md_table(show, cols) + [""]
    means = excess_means(gt, others)
    n_int = int((gt["lower"].notna() & gt["upper"].notna()).sum())
    if len(means):
        lines += [f"Means over every instance with a certified interval ({n_int} of {len(gt)}; the interval is "
                  f"closed on {int((gt['gap'] <= PROVEN_GAP).sum())}): the mean excess over the optimum lies between "
                  "the mean of the low ends and the mean of the high ends; `worst` likewise. Not a mean over the "
                  "proven instances only.", ""]
        m = means.assign(mean=[_interval_cell(a, b) for a, b in zip(means.mean_low, means.mean_high)],
                         worst=[_interval_cell(a, b) for a, b in zip(means.worst_low, means.worst_high)])
        lines += md_table(m, [("label", "method", None), ("instances", "instances", None),
                              ("closed", "closed", None), ("no_plan", "no plan", None),
                              ("mean", "mean excess", None), ("worst", "worst", None)]) + [""]
        lines += ["(`T_low (below)`: how far T_low lies below the optimum, `[(lower - T_low) / lower, "
                  "(upper - T_low) / upper]`.)", ""] if "t_low" in gt else []
    agree = interval_agreement(df, reference)
    if len(agree):
        lines += [f"### Other exact methods against `{reference}`'s interval", "",
                  "Where the other method proved optimality (gap at most 1e-5): is its optimum inside the "
                  "reference's certified interval (1e-6 relative slack)? A model of the same problem must land "
                  "inside; a relaxation (joint assignment against region) or the time-indexed P1 (no synchronised "
                  "stages) may land below.", ""]
        lines += md_table(agree, [("label", "method", None), ("proven", "proven", None), ("inside", "inside", None),
                                  ("below", "below", None), ("above", "above", None)]) + [""]
    gt.to_csv(out / "gap_table.csv", index=False)
    return lines


def write_report(out: str | Path, df: pd.DataFrame | None = None, *, name: str = "", description: str = "",
                 command: str = "", reference: str | None = None, shift: float = 10.0,
                 target: float = 0.01) -> Path:
    """Write ``report.md`` and its figures into ``out``; returns the Markdown file."""
    out = Path(out)
    df = load_results(out) if df is None else df
    lines = [f"# Benchmark: {name}", ""]
    if description:
        lines += [description, ""]
    if command:
        lines += ["Made by", "", "```", command, "```", ""]
    lines += ["Tasks:", "", f"- {len(df)} rows, {df['instance'].nunique()} instances, "
              f"{df['label'].nunique()} methods", ""]

    ts = time_summary(df, shift)
    lines += ["## Status and times", "",
              f"Shifted geometric mean of wall time with shift {shift:g} s; a task that timed out or failed "
              "counts at its time limit. Wall time is the method's own run (no imports, no instance building).",
              ""]
    lines += _md(ts, [("label", "method", None, False), ("tasks", "tasks", None, False), ("ok", "ok", None, False),
                      ("timeout", "timeout", None, False), ("failed", "failed", None, False),
                      ("sgm_wall_s", "SGM wall (s)", 3, False), ("median_wall_s", "median wall (s)", 3, False)])
    lines.append("")
    bad = df[df["status"] == "failed"]
    if len(bad):
        lines += ["Failed tasks:", ""]
        lines += [f"- {r['instance']} / {r['label']}: {str(r['error'])[:200]}" for _, r in bad.iterrows()]
        lines.append("")

    if reference is not None and (df["label"] == reference).any():
        lines += _gap_lines(df, reference, out)

    lines += ["## Performance profiles", "",
              "Dolan-Moré: the share of instances on which a method is within a factor tau of the best. Each "
              "profile counts only the instances that every method in it was run on.", ""]
    exact = [lab for lab in dict.fromkeys(df["label"]) if df.loc[df["label"] == lab, "method"].iloc[0] in EXACT]
    by_problem: dict[str, list[str]] = {}
    for lab in exact:
        by_problem.setdefault(problem_of(df, lab), []).append(lab)
    for problem, labels in by_problem.items():
        prof = performance_profile(df, "time", labels)
        if prof.empty:
            continue
        png = f"profile_time_{problem}.png"
        plot_profile(prof, f"{problem}: time to a proven result", out / png)
        lines += [f"![time profile, {problem}]({png})", "",
                  f"Time profile of the exact methods of `{problem}` ({', '.join(labels)}): wall time of tasks that "
                  "proved optimality (gap at most 1e-5). One profile per problem: the optima of different problems "
                  "differ, so their times to a proof are not compared.", ""]
    prof = performance_profile(df[~df["method"].isin(BOUNDS)], "quality")
    if not prof.empty:
        plot_profile(prof, "plan quality (completion time)", out / "profile_quality.png")
        lines += ["![quality profile](profile_quality.png)", "",
                  "Quality profile: completion time of each method's verified plan against the best on the "
                  "instance (plans of every problem: a joint or P1 plan may beat every region stage plan).", ""]

    planners = df[~df["method"].isin(BOUNDS)]
    ttt = time_to_target(planners, target)
    pi = primal_integral(planners)
    agg = ttt.groupby("label", sort=False)["time_to_target_s"].agg(
        reached=lambda s: int(s.notna().sum()), tasks="size", median_s="median").reset_index()
    agg = agg.merge(pi.groupby("label", sort=False)["primal_integral_s"].median().reset_index(), on="label")
    lines += [f"## Time to target ({100 * target:g} % of the best plan) and primal integral", "",
              "From the verified plans each task reported as it ran: heuristics report their plan once, at the end "
              "(the P1 planner at every improvement); the stage MILP reports the heuristics' plans before its "
              "solves and its best verified plan after each variant. A solver's own incumbents are plans of its "
              "model, verified only once read back: they are in each row's `extra.runs[].trace` (with the dual "
              "bound over time), which the solver comparison uses.", ""]
    lines += _md(agg, [("label", "method", None, False), ("reached", "reached", None, False),
                       ("tasks", "tasks", None, False), ("median_s", "median time to target (s)", 3, False),
                       ("primal_integral_s", "median primal integral (s)", 3, False)])
    lines.append("")

    sw = sweep_summary(df)
    if not sw.empty:
        lines += ["## Completion time against the swept parameter", ""]
        for (fam, param), _ in sw.groupby(["family", "sweep_param"], sort=False):
            png = f"sweep_{fam}_{param}.png".replace("/", "_")
            plot_sweep(sw, fam, param, out / png)
            lines += [f"![{fam} {param}]({png})", ""]
            t = sw[(sw["family"] == fam) & (sw["sweep_param"] == param)].pivot_table(
                index="sweep_value", columns="label", values="mean")
            lines += ["| " + param + " | " + " | ".join(t.columns) + " |",
                      "|---|" + "|".join("---" for _ in t.columns) + "|"]
            for v, r in t.iterrows():
                lines.append(f"| {v:g} | " + " | ".join(_fmt(x, 1) for x in r.values) + " |")
            lines.append("")
        sw.to_csv(out / "sweep.csv", index=False)

    if df["label"].astype(str).str.contains("/").any():  # MODEL/SOLVER tasks: the solvers side by side
        from benchmarks.solver_report import write_solver_report

        write_solver_report(out, df, command=command)
        lines += ["## MILP solvers side by side", "", "[solvers.md](solvers.md): per solver, models solved, "
                  "shifted geometric mean, PAR-2, profiles, primal integrals, and every proven optimum against "
                  "the other solvers' bounds.", ""]

    lines += ["## Environment", "", *_environment_lines(df), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
