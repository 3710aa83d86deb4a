"""(P3): the exact least-detour waypoint against the paper's closed form, inside PMTP.

Every (P3) solve of PMTP on the paper scenario (seeds 0-19) also evaluates the
paper's closed form (read relative to p_k); this counts where the two differ,
where the closed form's point breaks D_s, r_U2U or the region, and by how much
its detour exceeds the exact one.

Run: ``python -m benchmarks.p3_closed_form --out results``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from benchmarks.environment import environment_markdown
from heuristics.pmtp import plan_pmtp
from seamless.build import build_instance
from seamless.scenario import ScenarioParams, generate_scenario


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args(argv)
    rows = []
    for seed in range(args.seeds):
        inst = build_instance(generate_scenario(ScenarioParams(), seed)).instance
        _, info = plan_pmtp(inst)
        rows.append({"seed": seed, "K": inst.num_cps, "M": inst.num_uavs, "p3_solves": info["p3_solves"],
                     "paper_worse": info["p3_paper_differs"], "paper_infeasible": info["p3_paper_infeasible"],
                     "paper_extra_detour_max_m": info["p3_paper_extra_detour_max"]})
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "p3_closed_form.csv", index=False)
    n = int(df.p3_solves.sum())
    text = [
        "# (P3): exact waypoint against the paper's closed form",
        "",
        f"Command: `python -m benchmarks.p3_closed_form --out {args.out}`. PMTP on the paper scenario, seeds "
        f"0-{args.seeds - 1} (beta_0 = -40 dB, `kmeans`); every (P3) solve on a candidate edge of the neighbour's path "
        "also evaluates the paper's closed form, read relative to p_k (`heuristics.geometry.paper_p3_point`).",
        "",
        f"- (P3) solves: {n}",
        f"- closed form with a longer detour than the exact point: {int(df.paper_worse.sum())} "
        f"({100 * df.paper_worse.sum() / max(n, 1):.1f} %)",
        f"- closed form's point outside the feasible set (D_s <= ||q - p_k|| <= r_U2U, within reach): "
        f"{int(df.paper_infeasible.sum())} ({100 * df.paper_infeasible.sum() / max(n, 1):.1f} %)",
        f"- largest extra detour of the closed form: {df.paper_extra_detour_max_m.max():.1f} m",
        "",
        "The closed form always lands on the circle of radius r_U2U about p_k, in the direction of the sum "
        "of the two edge ends seen from p_k. Where the edge crosses the disk the exact detour is zero and "
        "the closed form's is not; it is exact only where the optimum lies on that circle in that direction.",
        "",
        "## Machine",
        "",
        environment_markdown(),
        "",
    ]
    (args.out / "p3_closed_form.md").write_text("\n".join(text))
    print("\n".join(text[:10]))


if __name__ == "__main__":
    main()
