"""Channel model and coverage radii (paper eqs. 1-6, docs/model.md section 2).

All distances are horizontal (m) unless stated; every UAV flies at altitude
``H = params.altitude``. SNRs are linear (not dB).

- SN to UAV (eqs. 1-3): probabilistic LoS at vertical separation ``H``,
  transmit power ``P_s``.
- UAV to BS: the same model with vertical separation ``H - H_B`` (in the
  elevation angle and in the distance) and transmit power ``P_u``.
- UAV to UAV (eq. 6): free-space LoS, ``P_u beta_0 / (sigma^2 d^2)``.

The SN-UAV and UAV-BS SNRs fall strictly with ``r`` (for ``a, b, alpha > 0``,
which :class:`~seamless.scenario.ScenarioParams` enforces), so each radius is
the unique root of ``SNR(r) = threshold``; it is found by bracketing and
:func:`scipy.optimize.brentq`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from seamless.errors import InputError
from seamless.limits import MAX_LENGTH
from seamless.scenario import ScenarioParams

__all__ = [
    "p_los",
    "beta_g2u",
    "snr_g2u",
    "snr_u2b",
    "snr_u2u",
    "r_g2u",
    "r_u2u",
    "r_u2b",
    "Radii",
    "radii",
    "hover_time",
]

#: Absolute tolerance (m) of the root finder for the radii.
RADIUS_XTOL = 1e-4

_MAX_BRACKET = MAX_LENGTH  # m; beyond this the search for a bracket gives up (seamless.limits)


def _distances(r: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(r, dtype=float)
    if np.any(arr < 0) or np.any(np.isnan(arr)):
        raise InputError(name, r, "horizontal distance must be >= 0")
    return arr


def _out(x: np.ndarray) -> float | np.ndarray:
    return float(x) if np.ndim(x) == 0 else x


def _p_los(r: np.ndarray, height: float, params: ScenarioParams) -> np.ndarray:
    theta = np.degrees(np.arctan2(height, r))  # elevation angle; 90 degrees at r = 0
    with np.errstate(over="ignore"):  # exp overflowing to inf gives the right limit, P_LoS = 0
        return 1.0 / (1.0 + params.a * np.exp(-params.b * (theta - params.a)))


def _gain(r: np.ndarray, height: float, params: ScenarioParams) -> np.ndarray:
    p = _p_los(r, height, params)
    d2 = height**2 + r**2
    return (p + params.kappa * (1.0 - p)) * params.beta_0 * d2 ** (-params.alpha / 2.0)


def p_los(r: ArrayLike, params: ScenarioParams) -> float | np.ndarray:
    """LoS probability of the SN-UAV link, eq. (1).

    ``P_LoS(r) = 1 / (1 + a exp(-b (theta - a)))`` with the elevation angle
    ``theta = atan(H / r)`` in degrees (90 degrees at ``r = 0``).

    Parameters
    ----------
    r
        Horizontal distance(s) (m), >= 0; scalars or arrays.
    params
        Scenario parameters (``a``, ``b``, ``altitude``).
    """
    return _out(_p_los(_distances(r, "r"), params.altitude, params))


def beta_g2u(r: ArrayLike, params: ScenarioParams) -> float | np.ndarray:
    """Expected SN-UAV channel gain, eq. (2) (linear).

    ``(P_LoS + kappa (1 - P_LoS)) beta_0 d^-alpha`` with ``d = sqrt(H^2 + r^2)``.
    """
    return _out(_gain(_distances(r, "r"), params.altitude, params))


def snr_g2u(r: ArrayLike, params: ScenarioParams) -> float | np.ndarray:
    """Expected SN-UAV SNR, eq. (3): ``P_s beta_G2U(r) / sigma^2`` (linear)."""
    g = _gain(_distances(r, "r"), params.altitude, params)
    return _out(params.p_s * g / params.noise_w)


def snr_u2b(r: ArrayLike, params: ScenarioParams) -> float | np.ndarray:
    """Expected UAV-BS SNR (linear).

    Eq. (2)-(3) with the vertical separation ``H - H_B`` in place of ``H``
    (in the elevation angle and in the distance) and power ``P_u``.
    """
    g = _gain(_distances(r, "r"), params.altitude - params.bs_height, params)
    return _out(params.p_u * g / params.noise_w)


def snr_u2u(d: ArrayLike, params: ScenarioParams) -> float | np.ndarray:
    """UAV-UAV SNR, eq. (6): ``P_u beta_0 / (sigma^2 d^2)`` (linear).

    ``d`` is the distance between the two UAVs (m), > 0 (both fly at ``H``).
    """
    arr = np.asarray(d, dtype=float)
    if np.any(~(arr > 0)):
        raise InputError("d", d, "UAV-UAV distance must be > 0")
    return _out(params.p_u * params.beta_0 / (params.noise_w * arr**2))


def _radius(
    snr: Callable[[float], float], threshold_db: float, field: str, link: str
) -> float:
    """Root of ``SNR(r) = threshold`` for an SNR falling strictly in ``r``."""

    def f(r: float) -> float:  # in dB: well scaled over the whole bracket
        with np.errstate(divide="ignore"):  # an SNR that underflows to 0 is -inf dB
            return 10.0 * np.log10(snr(r)) - threshold_db

    f0 = f(0.0)
    if f0 <= 0.0:
        raise InputError(
            field, threshold_db,
            f"{link} threshold is not below the SNR directly beneath the UAV "
            f"({f0 + threshold_db:.3f} dB at r = 0); the coverage radius would be zero",
        )
    hi = 1.0
    while f(hi) > 0.0:
        hi *= 2.0
        if hi > _MAX_BRACKET:
            raise InputError(
                field, threshold_db,
                f"{link} SNR stays above the threshold up to r = {_MAX_BRACKET:g} m, "
                "the largest supported distance (seamless.limits)",
            )
    lo = hi / 2.0 if hi > 1.0 else 0.0
    return float(brentq(f, lo, hi, xtol=RADIUS_XTOL))


def r_g2u(params: ScenarioParams) -> float:
    """UAV ground coverage radius ``r_G2U`` (m): ``snr_g2u(r) = gamma_G2U^th``.

    Raises
    ------
    InputError
        Naming ``gamma_g2u_db`` when the threshold is not below the SNR at
        ``r = 0``.
    """
    return _radius(lambda r: float(snr_g2u(r, params)), params.gamma_g2u_db,
                   "gamma_g2u_db", "SN-UAV")


def r_u2b(params: ScenarioParams) -> float:
    """UAV-BS coverage radius ``r_U2B`` (m): ``snr_u2b(r) = gamma_U2B^th``.

    Raises
    ------
    InputError
        Naming ``gamma_u2b_db`` when the threshold is not below the SNR at
        ``r = 0``.
    """
    return _radius(lambda r: float(snr_u2b(r, params)), params.gamma_u2b_db,
                   "gamma_u2b_db", "UAV-BS")


def r_u2u(params: ScenarioParams) -> float:
    """UAV-UAV coverage radius (m), closed form below eq. (6).

    ``r_U2U = sqrt(P_u beta_0 / (sigma^2 gamma_U2U^th))``.

    Raises
    ------
    InputError
        Naming ``r_u2u`` when the radius is beyond the largest supported
        distance, ``seamless.limits.MAX_LENGTH``.
    """
    r = float(np.sqrt(params.p_u * params.beta_0 / (params.noise_w * params.gamma_u2u)))
    if not r <= MAX_LENGTH:
        raise InputError(
            "r_u2u", r,
            f"the UAV-UAV radius of p_u, beta_0_db, noise_dbm and gamma_u2u_db is beyond "
            f"the largest supported distance, {MAX_LENGTH:g} m (seamless.limits)",
        )
    return r


@dataclass(frozen=True)
class Radii:
    """The three coverage radii (horizontal, m).

    Attributes
    ----------
    g2u
        SN-UAV ground coverage radius ``r_G2U``.
    u2u
        UAV-UAV range ``r_U2U``.
    u2b
        UAV-BS range ``r_U2B``.
    """

    g2u: float
    u2u: float
    u2b: float


def radii(params: ScenarioParams) -> Radii:
    """All three radii of ``params``."""
    return Radii(g2u=r_g2u(params), u2u=r_u2u(params), u2b=r_u2b(params))


def hover_time(
    sns_xy: ArrayLike, bits: ArrayLike, cp_xy: ArrayLike, params: ScenarioParams
) -> float:
    """Minimum hover time at a CP under the optimal FDMA split, eq. (5) (s).

    ``T_k = sum_n Q_n / (B log2(1 + snr_g2u(||w_n - p_k||)))``.

    Parameters
    ----------
    sns_xy
        Positions ``w_n`` of the cluster's SNs, shape ``(n, 2)`` or ``(2,)``.
    bits
        Their data sizes ``Q_n`` (bit): a scalar or shape ``(n,)``.
    cp_xy
        CP position ``p_k``, shape ``(2,)``.
    params
        Scenario parameters.

    Returns
    -------
    float
        The hover time; 0 for an empty cluster.
    """
    w = np.asarray(sns_xy, dtype=float).reshape(-1, 2)
    q = np.broadcast_to(np.asarray(bits, dtype=float), (len(w),))
    p = np.asarray(cp_xy, dtype=float)
    if p.shape != (2,):
        raise InputError("cp_xy", cp_xy, "expected a point [x, y]")
    if np.any(~(q > 0)):
        raise InputError("bits", bits, "data sizes must be > 0")
    r = np.hypot(w[:, 0] - p[0], w[:, 1] - p[1])
    rate = params.bandwidth * np.log2(1.0 + snr_g2u(r, params))
    return float(np.sum(q / rate))
