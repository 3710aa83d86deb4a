"""Algorithm 1 on the paper scenario at seeds 0-19, for both clustering methods.

Checks what the core promises: every SN within ``r_G2U`` of its CP, no cluster
above ``N_th``, and ``M`` from eq. (17); and records ``K``, ``M`` and the
farthest CP, to set beside the paper's 19 clusters and 3 subregions.

Run: ``python -m benchmarks.clustering_seeds --out results``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.environment import environment_markdown
from seamless.build import build_instance
from seamless.regions import num_uavs_needed, reach
from seamless.scenario import ScenarioParams, generate_scenario


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args(argv)
    rows = []
    for method in ("kmeans", "balanced"):
        for seed in range(args.seeds):
            b = build_instance(generate_scenario(ScenarioParams(clustering=method), seed))
            inst, cl, rad = b.instance, b.clustering, b.radii
            far = float(np.max(np.linalg.norm(inst.cp_xy - np.asarray(inst.bs), axis=1)))
            rows.append({
                "clustering": method, "seed": seed, "K": inst.num_cps, "M": inst.num_uavs,
                "K_values_tried": cl.num_rounds, "d_max_m": cl.d_max, "r_g2u_m": rad.g2u,
                "n_max": cl.n_max, "n_min": int(cl.sizes.min()), "n_th": b.scenario.params.n_th,
                "farthest_cp_m": far, "reach_3_uavs_m": reach(3, rad.u2b, rad.u2u),
                "M_eq17": num_uavs_needed([far], rad.u2b, rad.u2u),
                "within_r_g2u": cl.d_max <= rad.g2u, "within_n_th": cl.n_max <= b.scenario.params.n_th,
            })
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "clustering_seeds.csv", index=False)
    ok = bool(df.within_r_g2u.all() and df.within_n_th.all() and (df.M == df.M_eq17).all())
    summary = df.groupby("clustering").agg(
        K_mean=("K", "mean"), K_min=("K", "min"), K_max=("K", "max"),
        M_3=("M", lambda s: int((s == 3).sum())), M_4=("M", lambda s: int((s == 4).sum())),
        d_max_worst=("d_max_m", "max"), n_max_worst=("n_max", "max"), n_min_least=("n_min", "min"),
    )
    text = [
        "# Algorithm 1 on the paper scenario, seeds 0-19",
        "",
        "Command: `python -m benchmarks.clustering_seeds --out results` (per-seed rows in `clustering_seeds.csv`).",
        f"1000 SNs on 8 km x 8 km, BS at the corner, beta_0 = -40 dB, r_G2U = {df.r_g2u_m.iloc[0]:.2f} m, "
        f"N_th = 60; 3 UAVs reach {df.reach_3_uavs_m.iloc[0]:.0f} m.",
        "",
        f"Every seed, both methods: every SN within r_G2U, no cluster above N_th, M equal to eq. (17): "
        f"**{'yes' if ok else 'NO'}**.",
        "",
        "| clustering | K mean | K min | K max | seeds with M = 3 | seeds with M = 4 | worst d_max (m) | largest cluster | smallest cluster |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for method, r in summary.iterrows():
        text.append(
            f"| {method} | {r.K_mean:.2f} | {int(r.K_min)} | {int(r.K_max)} | {int(r.M_3)} | {int(r.M_4)} | "
            f"{r.d_max_worst:.1f} | {int(r.n_max_worst)} | {int(r.n_min_least)} |"
        )
    text += [
        "",
        "The paper reports 19 clusters and 3 subregions. Here the radius `r_G2U` binds, not the capacity: "
        "K-means minimises squared distances, not the largest one, so a few SNs at cell corners keep "
        "breaking the radius and K grows well past `ceil(1000/60) = 17`. Where the farthest CP lies beyond "
        "the reach of 3 UAVs, eq. (17) asks for 4.",
        "",
        "## Machine",
        "",
        environment_markdown(),
        "",
    ]
    (args.out / "clustering_seeds.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
