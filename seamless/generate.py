"""CP instances generated directly, without a sensor-level scenario.

Small, seeded instances for tests and for the exact formulations: ``K`` CPs
placed uniformly (by area) in the quarter disk of radius ``r_u2b + (M - 1)
r_u2u`` in front of a BS at the corner, as in the paper's geometry, with hover
times uniform in a range. Owners follow from the region division (eq. 18).
"""

from __future__ import annotations

import math

import numpy as np

from seamless.errors import InputError
from seamless.instance import CP, Instance, check_parameters
from seamless.jsonio import seed as _seed
from seamless.limits import MAX_CPS, MAX_TIME
from seamless.regions import reach, region_index

__all__ = ["generate_instance"]


def generate_instance(
    num_cps: int,
    num_uavs: int,
    seed: int,
    *,
    r_u2u: float = 3349.654391578277,
    r_u2b: float = 3425.2275512804763,
    v_max: float = 30.0,
    d_safe: float = 30.0,
    hover: tuple[float, float] = (5.0, 30.0),
    fill: float = 1.0,
    name: str | None = None,
) -> Instance:
    """A seeded random CP instance.

    Parameters
    ----------
    num_cps, num_uavs
        ``K`` and ``M``.
    seed
        Seed of ``numpy.random.default_rng``.
    r_u2u, r_u2b, v_max, d_safe
        As in the instance; the defaults are the paper scenario's radii.
    hover
        Range of the uniform hover times (s).
    fill
        CPs lie within ``fill`` times the reach of the rings (``0 < fill <= 1``).
    """
    if not 1 <= num_cps <= MAX_CPS:
        raise InputError("num_cps", num_cps, f"expected 1 to {MAX_CPS} CPs")
    _seed(seed)
    if not 0 < fill <= 1:
        raise InputError("fill", fill, "must be in (0, 1]")
    lo, hi = hover
    if not 0 <= lo <= hi <= MAX_TIME:
        raise InputError("hover", hover, f"expected 0 <= low <= high <= {MAX_TIME:g} s")
    check_parameters(num_uavs, r_u2u, r_u2b, v_max, d_safe)
    rng = np.random.default_rng(seed)
    R = fill * reach(num_uavs, r_u2b, r_u2u)
    rad = R * np.sqrt(rng.uniform(0.0, 1.0, num_cps))
    ang = rng.uniform(0.0, math.pi / 2, num_cps)
    xy = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    hov = rng.uniform(lo, hi, num_cps)
    cps = tuple(
        CP((float(x), float(y)), float(h), region_index(float(r), r_u2b, r_u2u))
        for (x, y), h, r in zip(xy, hov, rad)
    )
    return Instance(
        name=name or f"gen-k{num_cps}-m{num_uavs}-s{seed}",
        bs=(0.0, 0.0),
        num_uavs=num_uavs,
        r_u2u=r_u2u,
        r_u2b=r_u2b,
        v_max=v_max,
        d_safe=d_safe,
        cps=cps,
        source={
            "generator": "generate_instance",
            "num_cps": num_cps, "num_uavs": num_uavs, "seed": seed, "hover": list(hover), "fill": fill,
        },
    )
