"""P1 against P2: what the synchronised stages of P2 cost (issue 6).

For the small instances of the gap tables (``benchmarks.gap_tables.family``,
``K <= 6``, ``M <= 3``; region assignment) and every step ``dt``, the
time-indexed MILP of P1 (:mod:`formulations.time_milp`) is solved with a time
limit and one thread, coarsest ``dt`` first, each grid's plan subdivided as
the next finer grid's first incumbent (so a finer grid never ends worse than a
coarser one whose step it divides); its grid optimum (``L dt``) and the same plan re-timed
with exact norms (``time-milp+retime``) are set beside the P2 stage optimum.

The P2 optimum is read from ``results/gaps/gaps.csv`` (certified there: the
best verified stage plan, with its certified gap) unless ``--solve-p2`` asks
for a fresh ``solve_stage_milp`` with the same time limit. Every time-indexed
plan counted here passed the verifier; every plan is written to ``plans/`` so
that the figures need no new solve.

Rows are appended to ``p1_vs_p2.csv`` as each solve finishes; a rerun skips
rows already there (delete the file to start afresh). ``--report-only``
rewrites ``README.md`` and the figures from the CSV.

Run: ``python -m benchmarks.p1_vs_p2 --out results/p1_vs_p2 --dt 20 10 5 --time-limit 60 --threads 1``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import pandas as pd

from benchmarks.environment import environment_markdown
from benchmarks.gap_tables import family
from seamless.instance import Instance
from seamless.plan import load_plan, save_plan

CSV = "p1_vs_p2.csv"


#: The grid MILP's status when it proved its optimum: today's word, and Pyomo's in the committed CSV.
PROVEN = ("optimal", "convergenceCriteriaSatisfied")

def instances(max_k: int = 6, max_m: int = 3) -> list[Instance]:
    """The gap tables' instances with ``K <= max_k`` and ``M <= max_m``."""
    return [i for i in family() if i.num_cps <= max_k and i.num_uavs <= max_m]


def p2_reference(gaps_csv: Path) -> dict[str, dict]:
    if not gaps_csv.exists():
        return {}
    df = pd.read_csv(gaps_csv)
    return {r["instance"]: {"p2": r["upper"], "p2_lower": r["lower"], "p2_gap": r["gap"], "p2_status": r["status"],
                            "pmtp": r["pmtp"], "t_low": r["t_low"]} for _, r in df.iterrows()}


def run_one(inst: Instance, dt: float, time_limit: float, threads: int, out: Path, warm_grid=None) -> dict:
    from formulations.time_solve import solve_time_milp

    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    res = solve_time_milp(inst, dt=dt, time_limit=time_limit, threads=threads, warm_grid=warm_grid)
    wall = time.perf_counter() - t0
    run = res.runs[0] if res.runs else None
    cand = {c.source: c for c in res.candidates}
    row = dict(
        instance=inst.name, K=inst.num_cps, M=inst.num_uavs, dt=dt, horizon=res.horizon,
        horizon_source=res.horizon_source, grid_T=res.grid_completion_time, refined_T=res.refined_completion_time,
        best_T=res.upper_bound, best_from=res.plan_source, t_low=res.t_low,
        milp_status=run.status if run else None, milp_objective=run.objective if run else None,
        milp_bound=run.bound if run else None, milp_proven=run.proven_optimal if run else None,
        milp_wall_s=sum(r.wall_s for r in res.runs), build_s=run.build_s if run else None,
        nodes=sum(r.nodes or 0 for r in res.runs), sep_rounds=len(res.runs) - 1,
        binaries=run.num_binaries if run else None, constraints=run.num_constraints if run else None,
        wall_s=wall, load_before=load0, load_after=os.getloadavg()[0], time_limit=time_limit, threads=threads,
        not_counted="; ".join(f"{c.source}: {c.note}" for c in res.candidates if not c.counted),
        retime_T=cand["time-milp+retime"].completion_time if "time-milp+retime" in cand else None,
        exact_T=cand["time-milp+exact"].completion_time if "time-milp+exact" in cand else None,
        seed_retimed_T=next((c.completion_time for s, c in cand.items() if s.endswith("+retime") and s.startswith("grid(")), None),
    )
    plans = out / "plans"
    plans.mkdir(parents=True, exist_ok=True)
    row["notes"] = " | ".join(res.notes)
    if res.grid is not None:  # the grid plan itself, to seed the next finer grid on a resumed run
        g = res.grid
        (plans / f"{inst.name}-dt{dt:g}-grid.json").write_text(json.dumps(
            {"dt": g.dt, "source": g.source, "q": g.q.tolist(), "collect": g.collect.tolist(),
             "trees": [list(map(list, t)) for t in g.trees] if g.trees is not None else None}))
    if res.milp_plan is not None:
        save_plan(res.milp_plan, plans / f"{inst.name}-dt{dt:g}-milp.json")
    if res.plan is not None:
        save_plan(res.plan, plans / f"{inst.name}-dt{dt:g}-best.json")
    return row, res


def load_grid(path: Path):
    """A grid plan saved by :func:`run_one`, or ``None``."""
    import numpy as np

    from formulations.time_grid import GridPlan

    if not path.exists():
        return None
    d = json.loads(path.read_text())
    trees = None if d["trees"] is None else tuple(tuple(tuple(e) for e in t) for t in d["trees"])
    return GridPlan(q=np.array(d["q"], float), collect=np.array(d["collect"], int), trees=trees, dt=float(d["dt"]),
                    source=d["source"])


def figure(inst: Instance, plan_path: Path, png: Path, title: str) -> None:
    """The plan (trajectories, links at four instants) and a timeline: who collects, who flies, when."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from seamless.plotting import UAV_COLOURS, plot_plan

    plan = load_plan(plan_path, inst)
    T = plan.completion_time
    fig, (ax, tl) = plt.subplots(1, 2, figsize=(12.8, 6.0), gridspec_kw={"width_ratios": [1.1, 1]})
    plot_plan(inst, plan, ax=ax, times=[T * f for f in (0.15, 0.4, 0.65, 0.9)], title=title)
    for m, tr in enumerate(plan.uavs):
        seg = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1)
        for i in np.flatnonzero(seg > 1e-6):
            tl.barh(m, tr.t[i + 1] - tr.t[i], left=tr.t[i], height=0.35, color="0.75")
        for c in plan.collect:
            if c.uav == m:
                tl.barh(m, c.end - c.start, left=c.start, height=0.7, color=UAV_COLOURS[m % 10])
                tl.text((c.start + c.end) / 2, m, f"CP {c.cp}", ha="center", va="center", fontsize=7, color="w")
    tl.set_yticks(range(len(plan.uavs)), [f"UAV {m}" for m in range(len(plan.uavs))])
    tl.set_xlabel("t (s)")
    tl.set_xlim(0, T)
    tl.set_title("collecting (colour) and flying (grey)")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def report(df: pd.DataFrame, out: Path, command: str, ref: dict[str, dict], figures: list[tuple[str, str]]) -> None:
    def num(x, f="{:.1f}"):
        return "n/a" if x is None or pd.isna(x) else f.format(x)

    lines = [
        "# P1 against P2: the price of synchronised stages",
        "",
        "Time-indexed MILP of P1 (`formulations/time_milp.py`, region assignment, inscribed 32-gons for speed and "
        "ranges, hover rounded up to whole steps) against the P2 stage optimum on the gap tables' instances with "
        "K <= 6, M <= 3. Every P1 time below is of a plan that passed the verifier.",
        "",
        "Columns: `grid` = the MILP's best plan on the grid (L dt, the MILP's objective); `retime` = that plan's "
        "steps re-timed by the LP with exact norms (waypoints fixed); `exact` = its free waypoints and step "
        "durations re-optimised with exact norms (convex, Ipopt; trees and collection steps fixed); `refined` = the "
        "better of the two; `P2` = best verified stage plan of `results/gaps/gaps.csv` "
        "(certified gap there in `P2 gap`); `d %` = (refined - P2) / P2 (negative: P1's plan beats the P2 "
        "optimum); `MILP` = HiGHS's end status, with incumbent / dual bound of the grid model where it stopped at "
        "its limit; `wall` = the whole solve (seeding, build, MILP, verification).",
        "",
        "| instance | K | M | dt | N | grid | retime | exact | refined | P2 | P2 gap | d % | MILP | incumbent / bound | MILP s | wall s | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in df.sort_values(["K", "M", "instance", "dt"], ascending=[True, True, True, False]).iterrows():
        p2 = ref.get(r["instance"], {}).get("p2")
        p2gap = ref.get(r["instance"], {}).get("p2_gap")
        d = None if p2 is None or pd.isna(r["refined_T"]) else 100 * (r["refined_T"] - p2) / p2
        stopped = r["milp_status"] not in PROVEN
        ib = f"{num(r['milp_objective'])} / {num(r['milp_bound'])}" if stopped else "proven"
        lines.append(
            f"| {r['instance']} | {r['K']} | {r['M']} | {r['dt']:g} | {r['horizon']} | {num(r['grid_T'])} | "
            f"{num(r['retime_T'], '{:.2f}')} | {num(r['exact_T'], '{:.2f}')} | "
            f"{num(r['refined_T'], '{:.2f}')} | {num(p2, '{:.2f}')} | {num(None if p2gap is None else 100 * p2gap, '{:.3f} %')} | "
            f"{num(d, '{:+.2f}')} | {'optimal' if not stopped else r['milp_status']} | {ib} | {num(r['milp_wall_s'])} | "
            f"{num(r['wall_s'])} | {num(r['load_before'], '{:.2f}')} |"
        )
    bad = df[(df["refined_T"] < df["t_low"] - 1e-6 * df["t_low"])]
    lines += ["", f"Sanity: T_low (eq. 28, a valid lower bound on P1 in region mode) is at most every P1 time above "
              f"in {len(df) - len(bad)} of {len(df)} rows" + ("." if bad.empty else f"; NOT in: {', '.join(bad['instance'])}."),
              ""]
    lines += ["## Per instance: the best P1 plan against P2", "",
              "| instance | K | M | T_low | P2 (certified gap) | best P1 (dt) | P1 below P2 | P1 optimal (best P1 = T_low) |",
              "|---|---|---|---|---|---|---|---|"]
    ok = df.dropna(subset=["refined_T"])
    for name, sub in sorted(ok.groupby("instance"), key=lambda x: (x[1]["K"].iloc[0], x[1]["M"].iloc[0], x[0])):
        b = sub.loc[sub["refined_T"].idxmin()]
        p2 = ref.get(name, {}).get("p2")
        p2gap = ref.get(name, {}).get("p2_gap")
        below = None if p2 is None else 100 * (p2 - b["refined_T"]) / p2
        lines.append(f"| {name} | {b['K']} | {b['M']} | {num(b['t_low'], '{:.2f}')} | {num(p2, '{:.2f}')} "
                     f"({num(None if p2gap is None else 100 * p2gap, '{:.3f} %')}) | {b['refined_T']:.2f} ({b['dt']:g} s) | "
                     f"{num(below, '{:.2f} %')} | {'yes' if b['refined_T'] <= b['t_low'] * (1 + 1e-6) else 'not proven'} |")
    lines += ["", "## As dt shrinks", ""]
    g = df.groupby("dt")
    lines.append("| dt | solves | MILP proven | median MILP s | max MILP s | mean grid / P2 | mean refined / P2 | P1 beats P2 (refined < P2 - 1e-6) |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for dt, sub in sorted(g, key=lambda x: -x[0]):
        p2 = sub["instance"].map(lambda n: ref.get(n, {}).get("p2"))
        gr = (sub["grid_T"] / p2).mean()
        rt = (sub["refined_T"] / p2).mean()
        beats = int(((sub["refined_T"] - p2) < -1e-6 * p2).sum())
        lines.append(f"| {dt:g} | {len(sub)} | {int(sub['milp_status'].isin(PROVEN).sum())} | "
                     f"{sub['milp_wall_s'].median():.1f} | {sub['milp_wall_s'].max():.1f} | {gr:.4f} | {rt:.4f} | {beats} |")
    if figures:
        lines += ["", "## Where P1 beats P2", "",
                  "One figure per instance where the refined P1 plan is shorter than the P2 optimum (at its best dt): "
                  "left, the trajectories (squares: starts) and the backhaul links at four instants; right, when "
                  "each UAV collects (colour) and flies (grey).", ""]
        for png, cap in figures:
            lines += [f"![{cap}]({png})", "", cap, ""]
    hit = df[~df["milp_status"].isin(PROVEN)]
    lines += ["", "## Reading", "",
              "- **Why P1 can beat P2.** A stage plan makes every UAV wait while any one collects and makes all "
              "arrive together; in P1 a relay can reposition, or a collector fly on, while another UAV collects "
              "(the timelines above). Where the best P1 time equals `T_low`, it is P1's optimum (T_low bounds P1).",
              "- **Bounds.** Every P1 time is an upper bound on P1's optimum (a verified plan). HiGHS's dual bound "
              "(`incumbent / bound`) bounds only the grid model, never P1; the only lower bound on P1 here is "
              "`T_low`. So `P1 below P2` measures plans, and where P1 beats even the certified P2 lower bound "
              "(P2 gap about 0), the synchronisation provably costs at least that much on that instance.",
              "- **As dt shrinks** the grid's rounding (every hover and flight rounded up to whole steps; at "
              "dt = 20 s the 5-30 s hovers cost a whole step each) falls, so the grid optimum falls; the refined "
              "time need not fall monotonically, since the MILP optimises the grid time and the refinement is "
              "local to the structure it is given (collection steps, trees). The model grows as 1/dt in steps "
              "and HiGHS proves optimality less often: " + f"{len(hit)} of {len(df)} solves stopped at the "
              f"{df['time_limit'].iloc[0]:g} s limit (their incumbent and grid bound are in the table).",
              "- **Seeds.** Each solve's first incumbent is the shortest grid plan among PMTP (run at ranges "
              "shrunk to the inscribed polygon), PMTP, CSTP and the next coarser grid's MILP plan cut in "
              "halves; so, where that start is accepted, a finer grid ends no worse on the grid than the coarser one.",
              "- **Not covered**: joint assignment; K > 6; longer time limits. Load is the 1-minute load average "
              "when the solve started; the machine's 2 cores were shared with two other jobs, so times are "
              "indicative."]
    lines += ["", "## Command", "", "```bash", command, "```", "", "## Machine and versions", "",
              environment_markdown(), ""]
    (out / "README.md").write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.p1_vs_p2", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/p1_vs_p2"))
    ap.add_argument("--dt", type=float, nargs="+", default=[20.0, 10.0, 5.0])
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per MILP solve (all its rounds)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--max-k", type=int, default=6)
    ap.add_argument("--max-m", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="instance names to run (default: all of the family)")
    ap.add_argument("--gaps", type=Path, default=Path("results/gaps/gaps.csv"), help="where the P2 optima are")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    csv = out / CSV
    ref = p2_reference(args.gaps)
    insts = {i.name: i for i in instances(args.max_k, args.max_m)}
    if not args.report_only:
        done = set()
        if csv.exists():
            old = pd.read_csv(csv)
            done = {(r["instance"], float(r["dt"])) for _, r in old.iterrows()}
        for name, inst in insts.items():
            if args.only and name not in args.only:
                continue
            warm = None  # the coarser grid's plan seeds the finer grid (dt in decreasing order)
            for dt in sorted(args.dt, reverse=True):
                if (name, float(dt)) in done:
                    warm = load_grid(out / "plans" / f"{name}-dt{dt:g}-grid.json") or warm
                    continue
                row, res = run_one(inst, dt, args.time_limit, args.threads, out, warm)
                warm = res.grid if res.grid is not None else warm
                new = pd.DataFrame([row])
                if csv.exists():  # rewrite whole, so that a row with new columns never breaks the file
                    new = pd.concat([pd.read_csv(csv), new], ignore_index=True)
                new.to_csv(csv, index=False)
                print(f"{name} dt={dt:g}: grid {row['grid_T']}, retimed {row['refined_T']}, "
                      f"P2 {ref.get(name, {}).get('p2')}, MILP {row['milp_status']} {row['milp_wall_s']:.1f} s",
                      flush=True)
    df = pd.read_csv(csv)
    figures = []
    best_rows = df.loc[df.dropna(subset=["refined_T"]).groupby("instance")["refined_T"].idxmin()]
    for _, r in best_rows.iterrows():  # one figure per instance where P1 beats P2: its best dt
        p2 = ref.get(r["instance"], {}).get("p2")
        if p2 is None or pd.isna(r["refined_T"]) or r["refined_T"] >= p2 * (1 - 1e-6):
            continue
        plan_path = out / "plans" / f"{r['instance']}-dt{r['dt']:g}-milp.json"
        if not plan_path.exists() or r["instance"] not in insts:
            continue
        png = f"{r['instance']}-dt{r['dt']:g}.png"
        cap = (f"{r['instance']}, dt = {r['dt']:g} s: P1 plan (time-indexed MILP, refined) "
               f"{r['refined_T']:.2f} s against the P2 optimum {p2:.2f} s "
               f"({100 * (p2 - r['refined_T']) / p2:.2f} % shorter)")
        figure(insts[r["instance"]], plan_path, out / png, f"P1 {r['refined_T']:.1f} s vs P2 {p2:.1f} s (dt {r['dt']:g})")
        figures.append((png, cap))
    cmd_file = out / "command.txt"
    if args.report_only and cmd_file.exists():
        cmd = cmd_file.read_text().strip() + "\n# README and figures rewritten from the CSV by: python -m benchmarks.p1_vs_p2 --out " + str(out) + " --report-only"
    else:
        cmd = "python -m benchmarks.p1_vs_p2 " + " ".join(argv if argv is not None else sys.argv[1:])
        if not args.report_only:
            cmd_file.write_text(cmd + "\n")
    report(df, out, cmd, ref, figures)


if __name__ == "__main__":
    main()
