"""From a sensor-level scenario to a CP instance (Algorithm 1, eqs. 5, 17, 18).

The one path every method's input takes: radii from the channel model,
clusters and CPs from Algorithm 1, hover times from eq. (5), the number of
UAVs from eq. (17) and every CP's owner from eq. (18).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seamless.channel import Radii, radii
from seamless.clustering import Clustering, cluster_sns
from seamless.errors import InputError
from seamless.instance import CP, Instance
from seamless.limits import MAX_UAVS
from seamless.regions import num_uavs_needed, region_index
from seamless.scenario import Scenario, params_to_dict

__all__ = ["Built", "build_instance"]


@dataclass(frozen=True)
class Built:
    """A scenario with its radii, its clustering and its CP instance."""

    scenario: Scenario
    radii: Radii
    clustering: Clustering
    instance: Instance


def build_instance(scenario: Scenario, name: str | None = None, seed: int | None = None, *,
                   k_search: str = "auto") -> Built:
    """Cluster ``scenario`` and make its CP instance.

    Parameters
    ----------
    scenario
        The SNs and parameters.
    name
        Name of the instance; default ``scenario-<clustering>-n<N>-s<seed>``.
    seed
        Seed of the clusterer; default the scenario's seed.
    k_search
        How Algorithm 1 looks for K (:func:`seamless.clustering.cluster_sns`'s
        ``search``): ``"auto"`` (K one by one while that is cheap, then faster;
        the same K on every paper-scale scenario) or ``"sequential"`` (one by
        one always, Algorithm 1 literally, slow at 10,000 SNs).
    """
    p = scenario.params
    rad = radii(p)
    seed = scenario.seed if seed is None else seed
    bs = np.asarray(p.bs, dtype=float)
    # Every SN lies within r_G2U of its CP, so the farthest CP is at least this far
    # from the BS: refuse a scenario that needs too many UAVs before clustering it.
    far = float(np.max(np.linalg.norm(scenario.sns_xy - bs, axis=1))) - rad.g2u
    at_least = num_uavs_needed([far], rad.u2b, rad.u2u)
    if at_least > MAX_UAVS:
        raise InputError(
            "num_uavs", at_least,
            f"the SNs lie up to {far + rad.g2u:.0f} m from the BS; their CPs need at least this many UAVs "
            f"(eq. 17), more than the supported {MAX_UAVS}",
        )
    cl = cluster_sns(scenario, rad.g2u, seed=seed, search=k_search)
    dist = np.linalg.norm(cl.centroids - bs, axis=1)
    M = num_uavs_needed(dist, rad.u2b, rad.u2u)
    cps = tuple(
        CP(xy=(float(x), float(y)), hover=float(h), uav=region_index(float(d), rad.u2b, rad.u2u))
        for (x, y), h, d in zip(cl.centroids, cl.hover, dist)
    )
    inst = Instance(
        name=name or f"scenario-{cl.method}-n{scenario.num_sns}-s{seed}",
        bs=(float(bs[0]), float(bs[1])),
        num_uavs=M,
        r_u2u=rad.u2u,
        r_u2b=rad.u2b,
        v_max=p.v_max,
        d_safe=p.d_safe,
        cps=cps,
        source={
            "generator": "scenario",
            "seed": seed,
            "beta_0_db": p.beta_0_db,
            "r_g2u": rad.g2u,
            "params": params_to_dict(p),
        },
    )
    return Built(scenario=scenario, radii=rad, clustering=cl, instance=inst)
