"""Gap tables: how far the paper's heuristics and its lower bound are from the stage-model optimum.

For every instance of a family of small CP instances (generated directly, and
from small sensor scenarios), with region assignment:

- ``T_low`` (certified, eq. 28), the MILP's certified lower bound, the best
  verified upper bound after refinement, and the certified gap;
- PMTP, TTP and CSTP; PMTP's gap to the best upper bound (its gap to the
  optimum lies between that and its gap to the lower bound); ``T_low``'s gap;
- with joint assignment (where solved): the joint sandwich, and the price of
  the region division, ``(region upper - joint lower) / region upper`` at most.

Rows are appended to ``gaps.csv`` as each instance finishes; a rerun skips
instances already there (delete the file to start afresh). ``report`` turns the
CSV into ``gaps.md``.

Run: ``python -m benchmarks.gap_tables --out results/gaps``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd

from benchmarks.environment import environment_markdown
from formulations.solve import solve_stage_milp
from heuristics.base import PlanningError, run_method
from seamless.build import build_instance
from seamless.generate import generate_instance
from seamless.instance import Instance
from seamless.scenario import ScenarioParams, generate_scenario

GENERATED = [(k, m, s) for k in (4, 6, 8, 10, 12) for m in (2, 3) for s in (0, 1)]
SCENARIOS = [(n, s) for n in (60, 120) for s in (0, 1, 2)]  # 3 km x 3 km, beta_0 = -40 dB


def family(quick: bool = False) -> list[Instance]:
    out = [generate_instance(k, m, s) for k, m, s in GENERATED if not quick or k <= 6]
    for n, s in SCENARIOS[: 2 if quick else None]:
        sc = generate_scenario(ScenarioParams(area_x=3000.0, area_y=3000.0, num_sns=n), s)
        out.append(build_instance(sc, name=f"scenario-3km-n{n}-s{s}").instance)
    return out


def time_limit_for(inst: Instance, base: float) -> float:
    return base if inst.num_cps <= 8 else 2 * base


def run_instance(inst: Instance, base_limit: float, joint_max_k: int) -> dict:
    row: dict = {"instance": inst.name, "K": inst.num_cps, "M": inst.num_uavs}
    for name in ("pmtp", "ttp", "cstp"):
        try:
            row[name] = run_method(name, inst).times.completion_time
        except PlanningError as exc:
            row[name] = None
            row[f"{name}_error"] = str(exc)
    tl = time_limit_for(inst, base_limit)
    t0 = time.perf_counter()
    reg = solve_stage_milp(inst, time_limit=tl)
    row.update(
        time_limit_s=tl, region_wall_s=time.perf_counter() - t0, t_low=reg.t_low,
        lower=reg.lower_bound, upper=reg.upper_bound, gap=reg.gap, status=reg.status, upper_from=reg.plan_source,
        lower_dual=reg.runs[0].bound if reg.runs else None, lower_status=reg.runs[0].status if reg.runs else None,
        upper_status=reg.runs[1].status if len(reg.runs) > 1 else None,
        not_counted="; ".join(f"{c.source}: {c.note}" for c in reg.candidates if not c.counted),
    )
    if inst.num_cps <= joint_max_k:
        t1 = time.perf_counter()
        joint = solve_stage_milp(inst, assignment="joint", time_limit=tl)
        row.update(joint_lower=joint.lower_bound, joint_upper=joint.upper_bound, joint_gap=joint.gap,
                   joint_status=joint.status, joint_wall_s=time.perf_counter() - t1)
    return row


def report(df: pd.DataFrame, out: Path, command: str) -> None:
    def pct(x):
        return "n/a" if x is None or pd.isna(x) else f"{100 * x:.2f}"

    def num(x):
        return "n/a" if x is None or pd.isna(x) else f"{x:.1f}"

    lines = [
        "# Gap tables: the paper's heuristics and lower bound against the stage-model optimum",
        "",
        f"Command: `{command}`. Rows in `gaps.csv` (resumable). Region assignment unless said. "
        "Certified *for the stage model with at most K stages (motion-only stages allowed) and one tree per "
        "transition*: lower = max(T_low, dual bound of the lower variant, J = 32); upper = best verified plan "
        "(MILP plans refined with exact norms, and heuristic plans that fit). Times in seconds, gaps in %.",
        "",
        "PMTP gap = (PMTP - upper) / upper, a lower estimate of its gap to the optimum (exact when the "
        "certified gap is 0); PMTP gap to lower = (PMTP - lower) / PMTP, an upper estimate. T_low gap = "
        "(upper - T_low) / upper. Price of regions = (region upper - joint lower) / region upper, an upper "
        "estimate of what the region division costs.",
        "",
        "| instance | K | M | T_low | lower | upper | cert. gap | status | PMTP | TTP | CSTP | PMTP gap | PMTP gap to lower | T_low gap | joint lower | joint upper | price of regions |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for _, r in df.iterrows():
        pm_gap = (r.pmtp - r.upper) / r.upper if pd.notna(r.pmtp) and pd.notna(r.upper) else None
        pm_gap_lo = (r.pmtp - r.lower) / r.pmtp if pd.notna(r.pmtp) and pd.notna(r.lower) else None
        tl_gap = (r.upper - r.t_low) / r.upper if pd.notna(r.upper) and pd.notna(r.t_low) else None
        jl = r.get("joint_lower")
        price = (r.upper - jl) / r.upper if jl is not None and pd.notna(jl) and pd.notna(r.upper) else None
        lines.append(
            f"| {r.instance} | {r.K} | {r.M} | {num(r.t_low)} | {num(r.lower)} | {num(r.upper)} | {pct(r.gap)} | "
            f"{r.status} | {num(r.pmtp)} | {num(r.ttp)} | {num(r.cstp)} | {pct(pm_gap)} | {pct(pm_gap_lo)} | "
            f"{pct(tl_gap)} | {num(jl)} | {num(r.get('joint_upper'))} | {pct(price)} |"
        )
    solved = df[df.gap.notna() & (df.gap <= 1e-4)]
    lines += [
        "",
        f"Certified to a gap of at most 0.01 %: {len(solved)} of {len(df)} instances.",
    ]
    if len(solved):
        g = (solved.pmtp - solved.upper) / solved.upper
        t = (solved.upper - solved.t_low) / solved.upper
        lines += [
            f"On those, PMTP is on average {100 * g.mean():.2f} % above the optimum (median {100 * g.median():.2f} %, "
            f"worst {100 * g.max():.2f} %), and T_low on average {100 * t.mean():.2f} % below it "
            f"(worst {100 * t.max():.2f} %).",
        ]
    lines += ["", "## Machine", "", environment_markdown(), ""]
    (out / "gaps.md").write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/gaps"))
    ap.add_argument("--time-limit", type=float, default=60.0, help="per MILP solve for K <= 8 (doubled above)")
    ap.add_argument("--joint-max-k", type=int, default=8, help="solve joint mode up to this K")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / "gaps.csv"
    done = set(pd.read_csv(csv).instance) if csv.exists() else set()
    if not args.report_only:
        for inst in family(args.quick):
            if inst.name in done:
                continue
            row = run_instance(inst, args.time_limit, args.joint_max_k)
            pd.DataFrame([row]).to_csv(csv, mode="a", header=not csv.exists(), index=False)
            print({k: row[k] for k in ("instance", "lower", "upper", "gap", "pmtp")}, flush=True)
    command = "python -m benchmarks.gap_tables --out " + str(args.out)
    if args.time_limit != 60.0:
        command += f" --time-limit {args.time_limit:g}"
    report(pd.read_csv(csv), args.out, command)
    print((args.out / "gaps.md").read_text())


if __name__ == "__main__":
    main()
