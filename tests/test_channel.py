"""Tests of the channel model and the radii (docs/model.md section 2)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seamless.channel import (
    Radii,
    beta_g2u,
    hover_time,
    p_los,
    r_g2u,
    r_u2b,
    r_u2u,
    radii,
    snr_g2u,
    snr_u2b,
    snr_u2u,
)
from seamless.errors import InputError
from seamless.scenario import ScenarioParams

P = ScenarioParams()
distances = st.floats(min_value=0.0, max_value=1e5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(distances, distances)
def test_p_los_and_snr_monotone(r1, r2):
    lo, hi = min(r1, r2), max(r1, r2)
    assert p_los(lo, P) >= p_los(hi, P)
    assert snr_g2u(lo, P) >= snr_g2u(hi, P)
    assert snr_u2b(lo, P) >= snr_u2b(hi, P)
    if hi > lo + 1e-6 * max(1.0, hi):
        assert snr_g2u(lo, P) > snr_g2u(hi, P)


def test_p_los_by_hand():
    # At r = H the elevation angle is atan(1) = 45 degrees, so
    # P_LoS = 1 / (1 + 4.88 exp(-0.43 (45 - 4.88))) = 1 / (1 + 4.88 exp(-17.2516))
    #       = 1 / (1 + 4.88 * 3.2170e-8) = 0.99999984301...
    expected = 1.0 / (1.0 + 4.88 * math.exp(-0.43 * (45.0 - 4.88)))
    assert p_los(P.altitude, P) == pytest.approx(expected, rel=1e-12)
    assert p_los(100.0, P) == pytest.approx(0.999999843, abs=1e-9)
    # r = 0: 90 degrees.
    assert p_los(0.0, P) == pytest.approx(1.0 / (1.0 + 4.88 * math.exp(-0.43 * 85.12)), rel=1e-12)


def test_p_los_vectorised():
    r = np.array([0.0, 100.0, 1000.0])
    out = p_los(r, P)
    assert isinstance(out, np.ndarray) and out.shape == (3,)
    assert out[1] == pytest.approx(p_los(100.0, P))


def test_snr_g2u_at_zero_by_hand():
    # r = 0, P_LoS ~ 1: SNR = P_s beta_0 / (sigma^2 H^2) = 0.05 * 1e-4 / (1e-14 * 1e4) = 5e4.
    assert snr_g2u(0.0, P) == pytest.approx(5e4, rel=1e-9)
    assert beta_g2u(0.0, P) == pytest.approx(1e-8, rel=1e-9)


def test_r_u2u_by_hand():
    # r_U2U = sqrt(P_u beta_0 / (sigma^2 gamma)) with P_u = 0.1 W, beta_0 = 1e-4,
    # sigma^2 = -110 dBm = 1e-14 W, gamma = 10^1.95 = 89.1251 :
    # sqrt(1e-5 / 8.91251e-13) = sqrt(1.122018e7) = 3349.654 m.
    assert r_u2u(P) == pytest.approx(3349.654, abs=1e-3)
    assert snr_u2u(r_u2u(P), P) == pytest.approx(P.gamma_u2u, rel=1e-12)


def test_r_g2u_solves_threshold():
    r = r_g2u(P)
    assert snr_g2u(r, P) == pytest.approx(P.gamma_g2u, rel=1e-6)
    assert snr_g2u(r + 0.01, P) < P.gamma_g2u
    assert snr_g2u(r - 0.01, P) > P.gamma_g2u
    assert 1200.0 < r < 1300.0  # about 1261 m at the defaults


def test_r_u2b_solves_threshold():
    r = r_u2b(P)
    assert snr_u2b(r, P) == pytest.approx(P.gamma_u2b, rel=1e-6)
    assert snr_u2b(r + 0.01, P) < P.gamma_u2b
    assert snr_u2b(r - 0.01, P) > P.gamma_u2b
    assert 3400.0 < r < 3450.0  # about 3425 m at the defaults


def test_radii():
    rad = radii(P)
    assert isinstance(rad, Radii)
    assert (rad.g2u, rad.u2u, rad.u2b) == (r_g2u(P), r_u2u(P), r_u2b(P))


def test_hover_time_one_sn_by_hand():
    # One SN right beneath the CP: SNR = 5e4 (see above), rate = B log2(1 + 5e4)
    # = 2e6 * 15.60964 = 3.121928e7 bit/s, so 1e7 bits take 0.3203149 s.
    t = hover_time([[500.0, 500.0]], 1e7, [500.0, 500.0], P)
    assert t == pytest.approx(1e7 / (2e6 * math.log2(1.0 + 5e4)), rel=1e-9)
    assert t == pytest.approx(0.3203149, abs=1e-6)


def test_hover_time_sums():
    sns = np.array([[0.0, 0.0], [300.0, 400.0]])
    t = hover_time(sns, np.array([1e7, 2e7]), [0.0, 0.0], P)
    rates = P.bandwidth * np.log2(1.0 + snr_g2u(np.array([0.0, 500.0]), P))
    assert t == pytest.approx(1e7 / rates[0] + 2e7 / rates[1], rel=1e-12)


@pytest.mark.parametrize(
    ("field", "fn"), [("gamma_g2u_db", r_g2u), ("gamma_u2b_db", r_u2b)]
)
def test_zero_radius_threshold(field, fn):
    params = ScenarioParams(**{field: 60.0})  # far above the SNR at r = 0 (about 47-52 dB)
    with pytest.raises(InputError, match=rf"{field} = 60\.0: .*radius would be zero"):
        fn(params)


def test_negative_distance():
    with pytest.raises(InputError, match="r = -1.0"):
        snr_g2u(-1.0, P)
