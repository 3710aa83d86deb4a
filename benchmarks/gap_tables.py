"""Gap tables: the paper's heuristics and its lower bound against the stage-model optimum, from gaps.toml's rows.

A report, not a run: the tasks are ``benchmarks/configs/gaps.toml`` run by the
benchmark runner (``seamless bench benchmarks/configs/gaps.toml --out
results/bench/gaps``); this module reads that folder's ``results.parquet`` and
writes ``gaps.md`` and ``gaps.csv``. For every instance, with region
assignment (the problem ``p2-region``, docs/model.md section 11):

- ``T_low`` (certified, eq. 28) and the certified interval ``[lower, upper]``
  of the optimum (``benchmarks.report.gap_table``: the region stage MILP's
  sandwich, else ``[T_low, best verified region stage plan]``);
- PMTP, TTP, CSTP and PMTP refined, each with its certified excess over the
  optimum, ``[(t - upper) / upper, (t - lower) / lower]``;
- where the joint stage MILP ran: its sandwich, and the price of the region
  division, which lies in ``[max(0, L_region - U_joint), U_region - L_joint]``
  relative to ``U_region``.

Headline means cover every instance, as intervals (``benchmarks.report.excess_means``).

Run: ``python -m benchmarks.gap_tables --results results/bench/gaps --out results/gaps``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import pandas as pd

from benchmarks.report import PROVEN_GAP, excess_means, fmt, gap_table, load_results, md_table

__all__ = ["REGION", "JOINT", "HEURISTICS", "gaps_frame", "write", "main"]

REGION, JOINT = "milp-region", "milp-joint"
HEURISTICS = ("pmtp", "ttp", "cstp", "pmtp+refine")


def _cell(lo, hi) -> str:
    if pd.isna(lo) or pd.isna(hi):
        return "n/a"
    a, b = fmt(lo, 2, True), fmt(hi, 2, True)
    return a if a == b else f"{a[:-2]} to {b}"


def gaps_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The gap table of a gaps.toml run, with the joint sandwich and the price of the region division."""
    gt = gap_table(df, REGION).sort_values(["family", "K", "M", "instance"], kind="stable").reset_index(drop=True)
    if JOINT in gt:
        jl, ju = gt.get(f"{JOINT}_lower"), gt[JOINT]
        gt["joint_lower"], gt["joint_upper"] = jl, ju
        gt["price_low"] = ((gt["lower"] - ju).clip(lower=0.0)) / gt["upper"]
        gt["price_high"] = (gt["upper"] - jl) / gt["upper"]
    return gt


def write(gt: pd.DataFrame, out: Path, command: str, source: Path) -> Path:
    """``gaps.md`` and ``gaps.csv`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    gt.to_csv(out / "gaps.csv", index=False)
    labels = [h for h in HEURISTICS if h in gt]
    show = gt.copy()
    for lab in labels:
        show[f"{lab}_x"] = [_cell(a, b) for a, b in zip(gt[f"{lab}_vs_upper"], gt[f"{lab}_vs_lower"])]
    if "price_low" in gt:
        show["price"] = [_cell(a, b) for a, b in zip(gt["price_low"], gt["price_high"])]
    L = ["# Gap tables: the paper's heuristics and lower bound against the stage-model optimum", "",
         f"Command: `{command}`, a report over the runner's rows in `{source}` (made by `seamless bench "
         f"benchmarks/configs/gaps.toml --out {source}`; its `report.md` has the times). Region assignment "
         "(`p2-region`) unless said. Certified *for the stage model with at most K stages (motion-only stages "
         "allowed) and one tree per transition*: `lower` = max(T_low, dual bound of the lower variant, J = 32), "
         "`upper` = best verified plan (the MILP's plans refined with exact norms, and the heuristics' plans that "
         "fit); where the MILP did not run, `[T_low, best verified region stage plan]` (`from`). Times in "
         "seconds.", "",
         "Excess of a method over the optimum: `[(t - upper) / upper, (t - lower) / lower]`, one number where "
         "the interval is closed. `T_low below` = (upper - T_low) / upper. Price of the region division: "
         "`[max(0, lower - joint upper), upper - joint lower] / upper`.", ""]
    cols = [("instance", "instance", None), ("K", "K", None), ("M", "M", None), ("t_low", "T_low", 1),
            ("lower", "lower", 1), ("upper", "upper", 1), ("gap", "cert. gap", 3, True),
            ("interval_from", "from", None), ("ref_status", "MILP status", None)]
    cols += [c for lab in labels for c in ((lab, lab.upper() if lab in ("pmtp", "ttp", "cstp") else lab, 1),
                                           (f"{lab}_x", "excess", None))]
    cols += [("t_low_gap", "T_low below", 2, True)]
    if "price_low" in gt:
        cols += [("joint_lower", "joint lower", 1), ("joint_upper", "joint upper", 1), ("price", "price of regions", None)]
    L += md_table(show, cols) + [""]
    means = excess_means(gt, labels)
    n = int((gt["lower"].notna() & gt["upper"].notna()).sum())
    closed = int((gt["gap"] <= PROVEN_GAP).sum())
    L += [f"Proven optimal (certified gap at most 1e-5): {closed} of {len(gt)} instances; a certified interval on "
          f"{n}.", "",
          "Means and worst cases over **every** instance with an interval (the mean of the exact excesses lies "
          "between the two ends):", ""]
    m = means.assign(mean=[_cell(a, b) for a, b in zip(means.mean_low, means.mean_high)],
                     worst=[_cell(a, b) for a, b in zip(means.worst_low, means.worst_high)])
    L += md_table(m, [("label", "method", None), ("instances", "instances", None), ("closed", "interval closed", None),
                      ("mean", "mean excess over the optimum", None), ("worst", "worst", None)]) + [""]
    if "price_low" in gt:
        p = gt[gt["price_low"].notna() & gt["price_high"].notna()]
        L += [f"Price of the region division, over the {len(p)} instances the joint MILP ran on: mean "
              f"{_cell(p.price_low.mean(), p.price_high.mean())}, largest {_cell(p.price_low.max(), p.price_high.max())}"
              " (of the region optimum).", ""]
    from benchmarks.report import _environment_lines

    L += ["## Machine (of the rows)", "", *_environment_lines(load_results(source)), ""]
    path = out / "gaps.md"
    path.write_text("\n".join(L))
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m benchmarks.gap_tables", description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=Path("results/bench/gaps"),
                    help="results folder of a gaps.toml run (default results/bench/gaps)")
    ap.add_argument("--out", type=Path, default=Path("results/gaps"), help="output folder (default results/gaps)")
    args = ap.parse_args(argv)
    if not (args.results / "results.parquet").is_file():
        print(f"{ap.prog}: error: --results = {args.results}: no results.parquet there (run seamless bench "
              "benchmarks/configs/gaps.toml first)", file=sys.stderr)
        return 2
    df = load_results(args.results)
    if not (df["label"] == REGION).any():
        print(f"{ap.prog}: error: --results = {args.results}: no {REGION} rows (not a gaps.toml run)", file=sys.stderr)
        return 2
    command = " ".join(["python -m benchmarks.gap_tables", *(shlex.quote(a) for a in argv)])
    print(f"wrote {write(gaps_frame(df), args.out, command, args.results)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
