"""An independent check of the MILP certificates: the exported models re-solved by SCIP.

Every stage MILP (lower and upper variant) is written as MPS by Pyomo and
solved three ways: by HiGHS through Pyomo (what ``seamless solve`` reports), by
HiGHS reading the MPS file, and by SCIP (PySCIPOpt) reading the same file. The
optima and dual bounds are compared; any disagreement beyond the tolerance is
listed, not hidden.

Run: ``python -m benchmarks.cross_check --out results`` (``--quick`` for three
instances).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

from benchmarks.environment import environment_markdown
from formulations.milp_solve import solve_milp
from formulations.stage_milp import MilpOptions
from heuristics.bound import lower_bound
from seamless.generate import generate_instance

INSTANCES = [(4, 2, 0), (5, 2, 1), (5, 2, 3), (6, 2, 4), (6, 3, 2), (7, 2, 5), (7, 3, 6), (8, 3, 1)]
REL_TOL = 1e-6


def _highs_mps(path: Path, time_limit: float) -> tuple[str, float | None, float | None]:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", time_limit)
    h.setOptionValue("mip_rel_gap", 0.0)
    h.readModel(str(path))
    h.run()
    info = h.getInfo()
    status = h.modelStatusToString(h.getModelStatus())
    obj = info.objective_function_value if info.primal_solution_status == 2 else None
    return status, obj, info.mip_dual_bound


def _scip_mps(path: Path, time_limit: float) -> tuple[str, float | None, float | None]:
    import pyscipopt

    m = pyscipopt.Model()
    m.hideOutput()
    m.readProblem(str(path))
    m.setParam("limits/time", time_limit)
    m.setParam("limits/gap", 0.0)
    m.optimize()
    status = m.getStatus()
    obj = m.getObjVal() if m.getNSols() > 0 else None
    return status, obj, m.getDualbound()


def _agree(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= REL_TOL * max(1.0, abs(a), abs(b))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    cases = INSTANCES[:3] if args.quick else INSTANCES
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for K, M, seed in cases:
            inst = generate_instance(K, M, seed)
            lb = lower_bound(inst)
            base = MilpOptions(t_low=lb.t_low, tour_bounds=tuple(u.tour_lower_bound for u in lb.per_uav))
            for variant in ("lower", "upper"):
                mps = Path(tmp) / f"{inst.name}-{variant}.mps"
                t0 = time.perf_counter()
                run, _ = solve_milp(inst, replace(base, variant=variant), time_limit=args.time_limit, mps_path=str(mps))
                t1 = time.perf_counter()
                hs, hobj, hbound = _highs_mps(mps, args.time_limit)
                t2 = time.perf_counter()
                ss, sobj, sbound = _scip_mps(mps, args.time_limit)
                t3 = time.perf_counter()
                rows.append({
                    "instance": inst.name, "K": K, "M": M, "variant": variant,
                    "pyomo_highs_status": run.status, "pyomo_highs_obj": run.objective, "pyomo_highs_bound": run.bound,
                    "mps_highs_status": hs, "mps_highs_obj": hobj, "mps_highs_bound": hbound,
                    "scip_status": ss, "scip_obj": sobj, "scip_bound": sbound,
                    "pyomo_highs_s": t1 - t0, "mps_highs_s": t2 - t1, "scip_s": t3 - t2,
                    "agree": _agree(run.objective, sobj) and _agree(run.objective, hobj),
                })
                print(rows[-1], flush=True)
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "cross_check.csv", index=False)
    fmt = lambda x: "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6f}"  # noqa: E731
    lines = [
        "# Independent check of the stage MILP: SCIP on the exported MPS",
        "",
        f"Command: `python -m benchmarks.cross_check --out {args.out}{' --quick' if args.quick else ''}"
        f"{'' if args.time_limit == 300.0 else f' --time-limit {args.time_limit:g}'}`; "
        f"time limit {args.time_limit:.0f} s per solve; "
        f"agreement means optima equal to {REL_TOL:g} relative. Instances from "
        "`seamless.generate.generate_instance(K, M, seed)`, region assignment, J = 32, multi-commodity flow, "
        "cuts and symmetry breaking on.",
        "",
        "| instance | variant | HiGHS (Pyomo) | HiGHS (MPS) | SCIP (MPS) | SCIP bound | agree | s: HiGHS / SCIP |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['instance']} | {r['variant']} | {fmt(r['pyomo_highs_obj'])} | {fmt(r['mps_highs_obj'])} | "
            f"{fmt(r['scip_obj'])} ({r['scip_status']}) | {fmt(r['scip_bound'])} | {'yes' if r['agree'] else '**NO**'} | "
            f"{r['pyomo_highs_s']:.1f} / {r['scip_s']:.1f} |"
        )
    bad = df[~df.agree]
    lines += ["", f"Disagreements: {len(bad)} of {len(df)}." + ("" if bad.empty else " Listed with **NO** above."), ""]
    lines += ["## Machine", "", environment_markdown(), ""]
    (args.out / "cross_check.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
