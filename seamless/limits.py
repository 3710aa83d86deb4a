"""Tolerances of the verifier and the largest inputs the project accepts, with why.

The tolerances are docs/model.md section 5's: 1e-3 m on every distance (a link at
exactly its range is in range) and 1e-6 s on every time. Everything else here
bounds an input far beyond any size the project supports, so that a file or a
flag out of all proportion is refused when it is read, with the limit in the
message, rather than overflowing, hanging or producing a meaningless answer.

``MAX_LENGTH`` (coordinates, ranges, ``d_safe``, scenario lengths), 1e8 m
    2.5 times the Earth's circumference. At 1e8 m the float64 spacing is 1.5e-8 m,
    five orders below ``DIST_TOL``, and the verifier, which works on squared
    distances, still resolves ``DIST_TOL`` with room to spare. At 1e13 m one
    ulp of a squared distance is already about ``DIST_TOL`` of distance: the
    margin bisection could no longer reach its step (the hang of issue 11).
``MAX_TIME`` (hover times, plan times), 1e10 s
    317 years; the float64 spacing at 1e10 s is 1.9e-6 s, about ``TIME_TOL``,
    so a time tolerance of 1e-6 s still means something. (A plan longer than
    that, which takes hover times or distances and speeds near their limits,
    can be made but not read back.)
``MIN_SPEED``, ``MAX_SPEED``, 1e-3 to 3e8 m/s
    From 1 mm/s (crossing 1 km takes 11 days) to the speed of light.
``MAX_UAVS``, 64
    The paper's scenarios need 2 to 5 UAVs; the verifier checks every pair of
    the BS and the UAVs on every piece of the mission (quadratic in ``M``), and
    the exact formulations are out of reach long before 64.
``MAX_SNS``, ``MAX_CPS``, 10**6
    The paper uses 1000 SNs and the speed target is 10,000; Algorithm 1 at
    10**6 SNs would already take hours. An instance has at most one CP per SN.
``MAX_DB``, 300 dB
    dB fields (``beta_0_db``, ``noise_dbm``, the thresholds) within +-300 dB
    keep every linear value within 1e+-30 and their products finite; physical
    values are within +-200.
``MAX_KMEANS_N_INIT``, 1000
    scikit-learn's default is 1 restart, the project's 10.
``MAX_INT_DIGITS``, 309
    An integer in a file beyond the float range (1.8e308) fits no field; it is
    refused before Python converts it (which fails beyond 4300 digits).
``MAX_DEPTH``, 100
    Nesting of arrays and objects in an input file; the formats need 5.
"""

from __future__ import annotations

__all__ = [
    "DIST_TOL", "TIME_TOL", "MAX_LENGTH", "MAX_TIME", "MIN_SPEED", "MAX_SPEED", "MAX_UAVS",
    "MAX_SNS", "MAX_CPS", "MAX_DB", "MAX_KMEANS_N_INIT", "MAX_INT_DIGITS", "MAX_DEPTH",
]

DIST_TOL = 1e-3  # m
TIME_TOL = 1e-6  # s

MAX_LENGTH = 1e8  # m
MAX_TIME = 1e10  # s
MIN_SPEED = 1e-3  # m/s
MAX_SPEED = 3e8  # m/s
MAX_UAVS = 64
MAX_SNS = 10**6
MAX_CPS = 10**6
MAX_DB = 300.0
MAX_KMEANS_N_INIT = 1000
MAX_INT_DIGITS = 309
MAX_DEPTH = 100
