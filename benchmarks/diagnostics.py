"""Scenario-level diagnostics, as methods that only the benchmark runner offers (``command = "bench"``).

``clustering-limits``: which of Algorithm 1's two limits makes it stop where it
does (docs/model.md section 3). Algorithm 1 grows ``K`` from ``ceil(N / N_th)``
until every SN lies within ``r_G2U`` of its centroid *and* no cluster holds more
than ``N_th`` SNs. The method clusters the instance's own scenario twice more,
with the same clusterer and seed as the instance was made with:

- the capacity alone: ``r_G2U`` made unbounded (1e12 m), so only ``N_th`` can
  make ``K`` grow;
- the radius alone: ``N_th = N``, so ``K`` starts at 1 and only ``r_G2U`` can
  make it grow.

It needs an instance made from a scenario (its ``source`` names the scenario's
parameters and seed, as ``seamless.build.build_instance`` writes them); on any
other instance it fails with that reason. It makes no plan and proves no bound:
its row carries the three values of ``K`` (both limits, which is the
instance's own ``K``, the capacity alone, the radius alone) in ``extra``.
``benchmarks.reproduce`` runs it on the paper's point (experiment
``clustering``).

Why a method: the runner then keys, caches, schedules and records it like any
other task (one cache for the whole reproduction), and a config names it like
any other method.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

from seamless.instance import Instance
from seamless.method import Method, Options, Outcome, Progress, register

__all__ = ["LimitsOptions", "ClusteringLimits", "CAPACITY_ONLY_RADIUS"]

#: The radius (m) that stands for "unbounded" when the capacity alone is tried: beyond any area.
CAPACITY_ONLY_RADIUS = 1e12


@dataclass(frozen=True)
class LimitsOptions(Options):
    """``clustering-limits`` takes no options."""


@register
class ClusteringLimits(Method):
    """Algorithm 1 with the capacity alone and with the radius alone (module docstring)."""

    name = "clustering-limits"
    summary = "Algorithm 1 with the capacity N_th alone and with the radius r_G2U alone (scenario instances)"
    command = "bench"
    options_type = LimitsOptions

    def solve(self, instance: Instance, options: LimitsOptions, progress: Progress) -> Outcome:
        from seamless.channel import radii
        from seamless.clustering import cluster_sns
        from seamless.scenario import generate_scenario, params_from_dict

        t0 = time.perf_counter()
        src = dict(instance.source or {})
        if src.get("generator") != "scenario" or "params" not in src or src.get("seed") is None:
            return Outcome(self.name, "failed", "not_a_scenario", wall_s=time.perf_counter() - t0,
                           error=f"{instance.name} was not made from a scenario (its source names no scenario "
                                 "parameters and seed)")
        params, seed = params_from_dict(src["params"]), int(src["seed"])
        scenario = generate_scenario(params, seed)
        r = radii(params).g2u
        capacity_only = cluster_sns(scenario, CAPACITY_ONLY_RADIUS, seed=seed)
        radius_only = cluster_sns(dataclasses.replace(scenario, params=dataclasses.replace(params, n_th=params.num_sns)),
                                  r, seed=seed)
        info = {
            "K": instance.num_cps, "K_capacity_only": capacity_only.k, "K_radius_only": radius_only.k,
            "d_max_capacity_only": float(capacity_only.d_max), "n_max_radius_only": int(radius_only.n_max),
            "r_g2u": float(r), "k_initial": math.ceil(params.num_sns / params.n_th),
        }
        progress.report(note="clustering limits")
        return Outcome(self.name, "ok", "done", wall_s=time.perf_counter() - t0, info=info)
