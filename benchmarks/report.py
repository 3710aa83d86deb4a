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
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

__all__ = [
    "load_results", "gap_table", "shifted_geomean", "performance_profile", "time_to_target",
    "primal_integral", "ci95", "sweep_summary", "line_styles", "plot_lines", "plot_profile", "plot_sweep", "fmt",
    "md_table", "write_report", "HEURISTICS", "EXACT",
]

HEURISTICS = ("pmtp", "ttp", "cstp", "refine")
EXACT = ("stage-milp", "minlp", "time-milp")
#: A certified gap at most this is "proven optimal" (as formulations.solve.OPTIMAL_GAP).
PROVEN_GAP = 1e-5


def load_results(path: str | Path) -> pd.DataFrame:
    """The results of a run: a folder (its ``results.parquet``) or a Parquet/CSV file."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.parquet"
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


def gap_table(df: pd.DataFrame, reference: str) -> pd.DataFrame:
    """Per instance: ``T_low``, the reference's certified interval, every method against it.

    Columns ``<label>`` hold completion times (heuristics) or upper bounds
    (exact methods); ``<label>_vs_upper`` is ``(t - U) / U`` against the
    reference's upper bound ``U`` (a method at or below ``U`` has a gap of at
    most 0 to the optimum), ``<label>_vs_lower`` is ``(t - L) / t`` against its
    lower bound ``L``, the most the method can be above the optimum. ``t_low_gap``
    is ``(U - T_low) / U``: how far below the best plan ``T_low`` lies.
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
        out["t_low_gap"] = (out["ref_upper"] - out["t_low"]) / out["ref_upper"]
    for label in dict.fromkeys(df["label"]):
        if label == reference or df.loc[df["label"] == label, "method"].iloc[0] == "bound":
            continue
        d = _per_instance(df, label)
        value = d["completion_time"].where(d["completion_time"].notna(), d["upper_bound"])
        part = pd.DataFrame({"instance": d["instance"], label: value, f"{label}_status": d["status"]})
        if df.loc[df["label"] == label, "method"].iloc[0] in EXACT:
            part[f"{label}_lower"] = d["lower_bound"]
        out = out.merge(part, on="instance", how="left")
        out[f"{label}_vs_upper"] = (out[label] - out["ref_upper"]) / out["ref_upper"]
        out[f"{label}_vs_lower"] = (out[label] - out["ref_lower"]) / out[label]
    return out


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


# -- figures --------------------------------------------------------------------------------------
#: Line styles cycled over the labels of a figure: colour, marker and dash all change, so that curves that
#: coincide (several exact methods with the same optimum) stay distinguishable.
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
            "tab:olive", "tab:cyan", "black")
_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "*", "h")
_DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1)))


def line_styles(labels: Sequence[str], fixed: dict[str, dict] | None = None) -> dict[str, dict]:
    """A distinct ``(color, marker, linestyle)`` for every label (``fixed`` overrides some)."""
    out = {}
    for i, lab in enumerate(labels):
        out[lab] = {"color": _COLOURS[i % len(_COLOURS)], "marker": _MARKERS[i % len(_MARKERS)],
                    "linestyle": _DASHES[i % len(_DASHES)]}
        out[lab].update((fixed or {}).get(lab, {}))
    return out


def _axes(ax, width: float = 7.5):
    """``(fig, ax)``: a new figure when ``ax`` is None (then the caller saves and closes it)."""
    import matplotlib.pyplot as plt

    if ax is not None:
        return None, ax
    return plt.subplots(figsize=(width, 4.2))


def _finish(fig, ax, path: Path | None):
    """Legend outside the axes (it never covers a curve); save and close when ``path`` is given."""
    import matplotlib.pyplot as plt

    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    if fig is not None and path is not None:
        fig.tight_layout()
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
    return ax


def plot_profile(prof: pd.DataFrame, title: str, path: Path | None = None, ax=None):
    """Step curves of :func:`performance_profile`, one style per method; saved to ``path`` if given.

    Curves that coincide are drawn thinner the later they come, so that each one
    shows beside the others.
    """
    from matplotlib.ticker import ScalarFormatter

    fig, ax = _axes(ax)
    labels = list(dict.fromkeys(prof["label"]))
    styles = line_styles(labels)
    for i, lab in enumerate(labels):
        d = prof[prof["label"] == lab]
        st = styles[lab]
        ax.step(d["tau"], d["share"], where="post", label=lab, color=st["color"], linestyle=st["linestyle"],
                linewidth=max(3.0 - 0.22 * i, 0.9), marker=st["marker"], markevery=max(len(d) // 6, 1),
                markersize=4, alpha=0.9)
    ax.set_xscale("log", base=2)
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.set_xlabel("tau (ratio to the best on the instance, log scale)")
    ax.set_ylabel("share of instances")
    ax.set_ylim(0, 1.05)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return _finish(fig, ax, path)


def plot_lines(data: pd.DataFrame, x: str, *, label: str = "label", mean: str = "mean", ci: str | None = "ci95",
               xlabel: str = "", ylabel: str = "", title: str = "", styles: dict[str, dict] | None = None,
               path: Path | None = None, ax=None):
    """One line per ``label`` of ``mean`` against ``x``, with a band of +- ``ci`` (the 95 % half-width).

    The one plotting path of the sweep figures (``report.md``'s and the
    paper's). Distinct styles (:func:`line_styles`), legend outside.
    """
    fig, ax = _axes(ax)
    labels = list(dict.fromkeys(data[label]))
    styles = line_styles(labels, styles)
    for lab in labels:
        g = data[data[label] == lab].sort_values(x)
        st = styles[lab]
        ax.plot(g[x], g[mean], label=lab, color=st["color"], marker=st["marker"] or None,
                linestyle=st["linestyle"], markersize=5)
        if ci is not None and ci in g:
            band = g[ci].fillna(0.0)
            ax.fill_between(g[x], g[mean] - band, g[mean] + band, color=st["color"], alpha=0.15, lw=0)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    return _finish(fig, ax, path)


def plot_sweep(summary: pd.DataFrame, family: str, param: str, path: Path | None = None, ax=None):
    """Mean completion time against the swept parameter with 95 % bands (:func:`sweep_summary`)."""
    d = summary[(summary["family"] == family) & (summary["sweep_param"] == param)]
    return plot_lines(d, "sweep_value", xlabel=param, ylabel="completion time (s), mean and 95 % CI",
                      title=family, path=path, ax=ax)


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
        gt = gap_table(df, reference)
        others = [lab for lab in dict.fromkeys(df["label"]) if f"{lab}_vs_upper" in gt]
        lines += [f"## Gap table against `{reference}`", "",
                  f"Certified interval `[lower, upper]` of `{reference}`; `T_low` of eq. (28); every other method's "
                  "completion time (upper bound for exact methods), its excess over the reference's upper bound "
                  "`(t - U) / U` and at most `(t - L) / t` over the optimum.", ""]
        cols = [("instance", "instance", None, False), ("K", "K", None, False), ("M", "M", None, False)]
        if "t_low" in gt:
            cols.append(("t_low", "T_low", 1, False))
        cols += [("ref_lower", "lower", 1, False), ("ref_upper", "upper", 1, False), ("ref_gap", "gap", 3, True),
                 ("ref_status", "status", None, False)]
        if "t_low_gap" in gt:
            cols.append(("t_low_gap", "T_low below upper", 2, True))
        lines += _md(gt, cols)
        lines.append("")
        cols = [("instance", "instance", None, False)]
        for lab in others:
            cols += [(lab, lab, 1, False), (f"{lab}_vs_upper", f"{lab} vs U", 2, True)]
        lines += _md(gt, cols)
        lines.append("")
        proven = gt[gt["ref_gap"] <= PROVEN_GAP]
        if len(proven):
            lines += [f"On the {len(proven)} of {len(gt)} instances the reference proved optimal:", ""]
            for lab in others:
                v = proven[f"{lab}_vs_upper"].dropna()
                if len(v):
                    lines.append(f"- {lab}: mean {_fmt(v.mean(), 2, True)}, worst {_fmt(v.max(), 2, True)} "
                                 f"above the optimum ({len(v)} instances)")
            if "t_low_gap" in proven:
                v = proven["t_low_gap"].dropna()
                if len(v):
                    lines.append(f"- T_low: mean {_fmt(v.mean(), 2, True)}, worst {_fmt(v.max(), 2, True)} "
                                 "below the optimum")
            lines.append("")
        agree = interval_agreement(df, reference)
        if len(agree):
            lines += [f"### Other exact methods against `{reference}`'s interval", "",
                      "Where the other method proved optimality (gap at most 1e-5): is its optimum inside the "
                      "reference's certified interval (1e-6 relative slack)? A model of the same problem must land "
                      "inside; a relaxation (joint assignment against region) or the time-indexed P1 (no synchronised stages) may land below.", ""]
            lines += _md(agree, [("label", "method", None, False), ("proven", "proven", None, False),
                                 ("inside", "inside", None, False), ("below", "below", None, False),
                                 ("above", "above", None, False)])
            lines.append("")
        gt.to_csv(out / "gap_table.csv", index=False)

    lines += ["## Performance profiles", "",
              "Dolan-Moré: the share of instances on which a method is within a factor tau of the best.", ""]
    exact = [lab for lab in dict.fromkeys(df["label"]) if df.loc[df["label"] == lab, "method"].iloc[0] in EXACT]
    lines += ["Each profile counts only the instances that every method in it was run on.", ""]
    if exact:
        prof = performance_profile(df, "time", exact)
        if not prof.empty:
            plot_profile(prof, "time to a proven result", out / "profile_time.png")
            lines += ["![time profile](profile_time.png)", "",
                      "Time profile of the exact methods: wall time of tasks that proved optimality (gap at most 1e-5).", ""]
    prof = performance_profile(df[df["method"] != "bound"], "quality")
    if not prof.empty:
        plot_profile(prof, "plan quality (completion time)", out / "profile_quality.png")
        lines += ["![quality profile](profile_quality.png)", "",
                  "Quality profile: completion time of each method's verified plan against the best on the "
                  "instance.", ""]

    planners = df[~df["method"].isin(("bound",))]
    ttt = time_to_target(planners, target)
    pi = primal_integral(planners)
    agg = ttt.groupby("label", sort=False)["time_to_target_s"].agg(
        reached=lambda s: int(s.notna().sum()), tasks="size", median_s="median").reset_index()
    agg = agg.merge(pi.groupby("label", sort=False)["primal_integral_s"].median().reset_index(), on="label")
    lines += [f"## Time to target ({100 * target:g} % of the best plan) and primal integral", "",
              "From the incumbents each task reported as it ran: heuristics report their plan once, at the end; "
              "the stage MILP reports the heuristics' plans before its solves and its best plan after each "
              "variant (HiGHS's own incumbents during the search are not recorded), so its curve is coarse.", ""]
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

    lines += ["## Environment", "", *_environment_lines(df), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
