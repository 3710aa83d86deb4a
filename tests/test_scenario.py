"""Tests of scenario parameters, generation and files (docs/model.md section 1)."""

import dataclasses
import json
import re

import numpy as np
import pytest

from seamless.errors import InputError
from seamless.scenario import (
    Scenario,
    ScenarioParams,
    generate_scenario,
    load_params,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)


def test_defaults_are_the_papers():
    p = ScenarioParams()
    assert (p.area_x, p.area_y, p.num_sns, p.bits) == (8000.0, 8000.0, 1000, 1e7)
    assert (p.a, p.b, p.kappa, p.alpha) == (4.88, 0.43, 0.2, 2.0)
    assert (p.altitude, p.bs_height, p.v_max, p.d_safe, p.n_th) == (100.0, 20.0, 30.0, 30.0, 60)
    assert (p.bandwidth, p.p_u, p.p_s, p.noise_dbm) == (2e6, 0.1, 0.05, -110.0)
    assert (p.gamma_g2u_db, p.gamma_u2u_db, p.gamma_u2b_db) == (20.0, 19.5, 13.0)
    assert p.beta_0_db == -40.0 and p.bs == (0.0, 0.0) and p.clustering == "kmeans"
    assert p.beta_0 == pytest.approx(1e-4)
    assert p.noise_w == pytest.approx(1e-14)
    assert p.gamma_g2u == pytest.approx(100.0)
    assert p.gamma_u2b == pytest.approx(10**1.3)
    assert p.gamma_u2u == pytest.approx(10**1.95)


def test_generate_reproducible():
    p = ScenarioParams(num_sns=50)
    s1, s2 = generate_scenario(p, 3), generate_scenario(p, 3)
    assert s1 == s2
    assert s1.sns_xy.shape == (50, 2) and s1.sns_bits.shape == (50,)
    assert np.all(s1.sns_bits == 1e7)
    assert np.all((s1.sns_xy >= 0) & (s1.sns_xy <= 8000))
    assert generate_scenario(p, 4) != s1
    with pytest.raises(ValueError):
        s1.sns_xy[0, 0] = 1.0  # read-only


def test_json_round_trip(tmp_path):
    s = generate_scenario(ScenarioParams(num_sns=20, beta_0_db=-37.5, clustering="balanced"), 7)
    path = tmp_path / "s.json"
    save_scenario(s, path)
    assert load_scenario(path) == s
    assert scenario_from_dict(json.loads(path.read_text())) == s
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert load_params(path) == s.params


def test_missing_params_default_and_num_sns_from_sns():
    s = scenario_from_dict({"sns": [{"xy": [1.0, 2.0], "bits": 5.0}], "n_th": 10})
    assert s.params.num_sns == 1 and s.params.n_th == 10 and s.params.altitude == 100.0
    assert s.seed is None


def test_num_sns_mismatch():
    with pytest.raises(InputError, match=r"num_sns = 3: .*1 SNs"):
        scenario_from_dict({"num_sns": 3, "sns": [{"xy": [1.0, 2.0], "bits": 5.0}]})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("bits", 0.0), ("bits", -1.0),
        ("p_u", 0.0), ("p_s", -0.05), ("bandwidth", 0.0), ("v_max", 0.0),
        ("area_x", 0.0), ("area_y", -5.0), ("altitude", 0.0),
        ("n_th", 0), ("num_sns", 0), ("d_safe", -1.0),
        ("bs_height", 100.0), ("bs_height", 150.0),
        ("alpha", 0.0), ("alpha", -2.0),
        ("kappa", 0.0), ("kappa", 1.5),
        ("clustering", "dbscan"),
        ("n_th", 60.5),
    ],
)
def test_bad_params(field, value):
    with pytest.raises(InputError, match=re.escape(f"{field} = {value!r}:")):
        ScenarioParams(**{field: value})
    # The same through a file's dict.
    with pytest.raises(InputError, match=re.escape(f"{field} = {value!r}:")):
        scenario_from_dict({field: value, "sns": [{"xy": [1.0, 1.0], "bits": 1.0}]})


@pytest.mark.parametrize(
    ("field", "value"),
    [("altitude", "100"), ("n_th", "60"), ("bits", None), ("kappa", True), ("bs", [0.0])],
)
def test_wrong_types(field, value):
    with pytest.raises(InputError, match=re.escape(f"{field} = {value!r}:")):
        scenario_from_dict({field: value, "sns": [{"xy": [1.0, 1.0], "bits": 1.0}]})


def test_integral_float_accepted():
    assert ScenarioParams(n_th=60.0).n_th == 60
    assert isinstance(ScenarioParams(n_th=60.0).n_th, int)


def test_unknown_field():
    with pytest.raises(InputError, match=r"nth = 60: unknown scenario field; known: .*n_th"):
        scenario_from_dict({"nth": 60, "sns": [{"xy": [1.0, 1.0], "bits": 1.0}]})


def test_unknown_field_in_params_file(tmp_path):
    path = tmp_path / "cfg.json"
    path.write_text('{"altitud": 120}')
    with pytest.raises(InputError, match=r"altitud = 120: unknown scenario field"):
        load_params(path)


def test_load_params_only(tmp_path):
    path = tmp_path / "cfg.json"
    path.write_text('{"altitude": 120, "num_sns": 30, "seed": 4}')
    p = load_params(path)
    assert p == ScenarioParams(altitude=120.0, num_sns=30)
    with pytest.raises(InputError, match=r"sns = None: missing"):
        load_scenario(path)


def test_malformed_json(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"altitude": 100,\n "n_th": }')
    with pytest.raises(InputError, match=r"bad\.json.*line 2 column 10"):
        load_scenario(path)
    with pytest.raises(InputError, match=r"bad\.json.*line 2"):
        load_params(path)


def test_not_an_object(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(InputError, match=r"list\.json"):
        load_scenario(path)


def test_sn_outside_region():
    sns = [{"xy": [1.0, 1.0], "bits": 1.0}] * 12 + [{"xy": [8000.5, 10.0], "bits": 1.0}]
    with pytest.raises(InputError, match=re.escape("sns[12].xy = [8000.5, 10.0]: outside")):
        scenario_from_dict({"sns": sns})
    with pytest.raises(InputError, match=re.escape("sns[0].xy = [-1.0, 10.0]: outside")):
        Scenario(ScenarioParams(num_sns=1), np.array([[-1.0, 10.0]]), np.array([1.0]))


def test_sn_bad_bits():
    sns = [{"xy": [1.0, 1.0], "bits": 1.0}] * 3 + [{"xy": [1.0, 1.0], "bits": 0.0}]
    with pytest.raises(InputError, match=re.escape("sns[3].bits = 0.0:")):
        scenario_from_dict({"sns": sns})
    with pytest.raises(InputError, match=re.escape("sns[0].bits = '1e7':")):
        scenario_from_dict({"sns": [{"xy": [1.0, 1.0], "bits": "1e7"}]})


def test_sn_entry_errors():
    with pytest.raises(InputError, match=re.escape("sns[0].bits = None: missing")):
        scenario_from_dict({"sns": [{"xy": [1.0, 1.0]}]})
    with pytest.raises(InputError, match=re.escape("sns[0].q = 3:")):
        scenario_from_dict({"sns": [{"xy": [1.0, 1.0], "bits": 1.0, "q": 3}]})
    with pytest.raises(InputError, match=re.escape("sns[0].xy = [1.0]:")):
        scenario_from_dict({"sns": [{"xy": [1.0], "bits": 1.0}]})


def test_no_sns():
    with pytest.raises(InputError, match=re.escape("sns = []:")):
        scenario_from_dict({"sns": []})
    with pytest.raises(InputError, match="at least one SN"):
        Scenario(ScenarioParams(num_sns=1), np.empty((0, 2)), np.empty(0))


def test_params_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ScenarioParams().altitude = 3.0  # type: ignore[misc]


# -- issue 11: sizes far beyond the supported, and the seed of a file -------------------------
@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("beta_0_db", 1e6, "beyond the supported 300 dB"),
        ("noise_dbm", -1e6, "beyond the supported 300 dB"),
        ("num_sns", 100_000_000, "more than the supported 1000000 SNs"),
        ("num_sns", 10**400, "more than the supported 1000000 SNs"),
        ("area_x", 1e300, r"beyond the supported 1e\+08 m"),
        ("kmeans_n_init", 10**9, "more than the supported 1000 restarts"),
    ],
)
def test_sizes_far_beyond_the_supported_are_refused(field, value, match):
    with pytest.raises(InputError, match=match):
        ScenarioParams(**{field: value})


def test_radii_beyond_the_supported_distance_are_refused():
    from seamless.channel import radii

    with pytest.raises(InputError, match=r"r_u2u = .*: the UAV-UAV radius .* beyond the largest supported distance"):
        radii(ScenarioParams(p_u=1e300))
    with pytest.raises(InputError, match=r"gamma_u2b_db = -300.0: UAV-BS SNR stays above the threshold up to r = 1e\+08"):
        radii(ScenarioParams(gamma_u2b_db=-300.0))


def test_too_many_uavs_are_refused_before_clustering():
    from seamless.build import build_instance

    # 60 km square: eq. (17) needs far more than 64 UAVs for its far corner
    sc = generate_scenario(ScenarioParams(area_x=6e5, area_y=6e5, num_sns=50), seed=0)
    with pytest.raises(InputError, match="more than the supported 64"):
        build_instance(sc)


@pytest.mark.parametrize("value", [-3, "abc", 1.5, True])
def test_a_bad_seed_in_a_file_is_refused(tmp_path, value):
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps({"num_sns": 30, "seed": value}))
    with pytest.raises(InputError, match=re.escape(f"seed = {value!r}: expected a non-negative integer")):
        load_params(path)
    with pytest.raises(InputError, match=re.escape(f"seed = {value!r}: expected a non-negative integer")):
        scenario_from_dict({"seed": value, "sns": [{"xy": [1.0, 1.0], "bits": 1.0}]})
