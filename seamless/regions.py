"""Region division around the base station (paper eqs. 17-18, docs/model.md section 3).

Region 0 (the paper's region 1) is the disk ``||x - q0|| <= r_u2b``; region
``m >= 1`` is the ring ``r_u2b + (m-1) r_u2u < ||x - q0|| <= r_u2b + m r_u2u``.
UAV ``m`` serves the CPs of region ``m``; indices are 0-based as in files.

Every boundary is taken with the verifier's distance tolerance ``DIST_TOL``
(1e-3 m, docs/model.md section 5): a point at most ``DIST_TOL`` beyond a ring's
outer radius still belongs to that ring, as a link at most ``DIST_TOL``
beyond its range is still in range. Without it a CP exactly at the outer
reach of ``M`` rings can land in ring ``M`` by rounding (``(R - r_u2b) /
r_u2u`` evaluating to ``2.0000000000000004``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from seamless.limits import DIST_TOL

__all__ = ["region_index", "num_uavs_needed", "ring_radii", "reach"]


def region_index(distance: float, r_u2b: float, r_u2u: float) -> int:
    """0-based region of a point at ``distance`` from the BS (eq. 18).

    Examples
    --------
    >>> region_index(100.0, 1000.0, 500.0)
    0
    >>> region_index(1000.0, 1000.0, 500.0)
    0
    >>> region_index(1200.0, 1000.0, 500.0)
    1
    >>> region_index(1000.0005, 1000.0, 500.0)
    0
    """
    if distance <= r_u2b + DIST_TOL:
        return 0
    return int(math.ceil((distance - r_u2b - DIST_TOL) / r_u2u))


def num_uavs_needed(distances: Sequence[float] | np.ndarray, r_u2b: float, r_u2u: float) -> int:
    """Number of UAVs by eq. (17), and at least one.

    ``M = ceil((max_k ||p_k - q0|| - r_u2b) / r_u2u) + 1``, with the tolerance of
    :func:`region_index`: one more than the largest region index, so that
    every CP has its owner.
    """
    d = np.asarray(distances, dtype=float)
    if d.size == 0:
        return 1
    return region_index(float(d.max()), r_u2b, r_u2u) + 1


def reach(num_uavs: int, r_u2b: float, r_u2u: float) -> float:
    """Outer radius of the last region of ``num_uavs`` UAVs."""
    return r_u2b + (num_uavs - 1) * r_u2u


def ring_radii(num_uavs: int, r_u2b: float, r_u2u: float) -> list[float]:
    """Outer radius of every region, innermost first."""
    return [r_u2b + m * r_u2u for m in range(num_uavs)]
