"""CP instances: JSON form and validation (docs/model.md section 4)."""

from __future__ import annotations

import json

import pytest

from seamless.errors import InputError
from seamless.instance import instance_from_dict, load_instance, save_instance


def raw(**over):
    d = {
        "name": "tiny-k1-m2",
        "bs": [0.0, 0.0],
        "num_uavs": 2,
        "r_u2u": 3350.0,
        "r_u2b": 3425.0,
        "v_max": 30.0,
        "d_safe": 30.0,
        "cps": [{"xy": [1200.0, 800.0], "hover": 23.5, "uav": 0}],
        "source": {"generator": "hand"},
    }
    d.update(over)
    return d


def test_model_example_reads_and_round_trips(tmp_path):
    inst = instance_from_dict(raw(note="kept"))
    assert inst.num_cps == 1 and inst.cps[0].uav == 0 and inst.cps[0].hover == 23.5
    assert inst.extra == {"note": "kept"}
    save_instance(inst, tmp_path / "i.json")
    again = load_instance(tmp_path / "i.json")
    assert again == inst
    assert json.loads((tmp_path / "i.json").read_text())["note"] == "kept"


def test_owner_is_computed_by_region_when_absent():
    # rings: region 0 up to 3425 m, region 1 up to 6775 m
    inst = instance_from_dict(
        raw(cps=[{"xy": [3425.0, 0.0], "hover": 1.0}, {"xy": [3426.0, 0.0], "hover": 1.0},
                 {"xy": [0.0, 6775.0], "hover": 1.0}])
    )
    assert [cp.uav for cp in inst.cps] == [0, 1, 1]


@pytest.mark.parametrize(
    "over, field",
    [
        ({"cps": [{"xy": [0.0, 6776.0], "hover": 1.0}]}, r"cps\[0\]\.xy"),
        ({"cps": [{"xy": [10.0, 10.0], "hover": -1.0}]}, r"cps\[0\]\.hover = -1\.0"),
        ({"num_uavs": 0}, "num_uavs = 0"),
        ({"r_u2u": 0.0}, r"r_u2u = 0\.0"),
        ({"r_u2b": -5.0}, r"r_u2b = -5\.0"),
        ({"v_max": 0}, "v_max = 0"),
        ({"cps": [{"xy": [10.0, 10.0], "hover": 1.0, "uav": 2}]}, r"cps\[0\]\.uav = 2"),
        ({"cps": [{"xy": [10.0, 10.0], "hover": 1.0, "colour": "red"}]}, r"cps\[0\]\.colour"),
        ({"bs": [0.0]}, "bs"),
        ({"r_u2u": "far"}, "r_u2u = 'far'"),
    ],
)
def test_bad_instances_name_field_and_value(over, field):
    with pytest.raises(InputError, match=field):
        instance_from_dict(raw(**over))


def test_out_of_reach_message_explains():
    with pytest.raises(InputError, match="beyond the reach 6775.000 m"):
        instance_from_dict(raw(cps=[{"xy": [0.0, 7000.0], "hover": 1.0}]))


def test_missing_field_and_malformed_file(tmp_path):
    d = raw()
    del d["v_max"]
    with pytest.raises(InputError, match="v_max = None: required field is missing"):
        instance_from_dict(d)
    bad = tmp_path / "bad.json"
    bad.write_text('{"bs": [0, 0],')
    with pytest.raises(InputError, match="malformed JSON at line 1"):
        load_instance(bad)


# -- issue 11: the edges ----------------------------------------------------------------------
PAPER_U2B, PAPER_U2U = 3425.2275512804763, 3349.654391578277


def test_a_cp_exactly_at_the_outer_reach_belongs_to_the_last_ring():
    # (R - r_u2b) / r_u2u evaluates to 2.0000000000000004 here: without the verifier's
    # 1e-3 m tolerance the CP landed in a fourth ring ("cps[0].uav = 3: no such UAV")
    R = PAPER_U2B + 2 * PAPER_U2U
    inst = instance_from_dict(raw(num_uavs=3, r_u2b=PAPER_U2B, r_u2u=PAPER_U2U,
                                  cps=[{"xy": [R, 0.0], "hover": 1.0}, {"xy": [0.0, R + 5e-4], "hover": 1.0}]))
    assert [cp.uav for cp in inst.cps] == [2, 2]
    with pytest.raises(InputError, match=r"cps\[0\]\.xy"):  # beyond the tolerance it is out of reach
        instance_from_dict(raw(num_uavs=3, r_u2b=PAPER_U2B, r_u2u=PAPER_U2U,
                               cps=[{"xy": [R + 2e-3, 0.0], "hover": 1.0}]))


def test_ring_boundaries_take_the_distance_tolerance():
    from seamless.regions import num_uavs_needed, region_index

    assert region_index(3425.0005, 3425.0, 3350.0) == 0
    assert region_index(3425.002, 3425.0, 3350.0) == 1
    assert num_uavs_needed([PAPER_U2B + 2 * PAPER_U2U], PAPER_U2B, PAPER_U2U) == 3


def test_an_instance_needs_a_cp():
    with pytest.raises(InputError, match=r"cps = \[\]: an instance needs at least one CP"):
        instance_from_dict(raw(cps=[]))
    from seamless.generate import generate_instance

    with pytest.raises(InputError, match="num_cps = 0"):
        generate_instance(0, 2, 0)


@pytest.mark.parametrize(
    "over, match",
    [
        ({"r_u2b": 1e13}, r"r_u2b = 1.*: beyond the supported 1e\+08 m"),
        ({"r_u2u": 1e13}, r"r_u2u = 1.*: beyond the supported 1e\+08 m"),
        ({"cps": [{"xy": [1e299, 0.0], "hover": 1.0}]}, r"cps\[0\]\.xy\[0\] = 1e\+299: beyond the supported 1e\+08 m"),
        ({"bs": [1e300, 1e300]}, r"bs\[0\] = 1e\+300: beyond the supported 1e\+08 m"),
        ({"num_uavs": 100000}, "num_uavs = 100000: expected 1 to 64 UAVs"),
        ({"num_uavs": 10**400}, "num_uavs = 9999|num_uavs = 1000"),
        ({"v_max": 1e-300}, "v_max = 1e-300: expected 0.001 to 3e"),
        ({"d_safe": 1e300}, r"d_safe = 1e\+300: beyond the supported"),
        ({"cps": [{"xy": [1.0, 1.0], "hover": 1e300}]}, r"cps\[0\]\.hover = 1e\+300: expected 0 to 1e\+10 s"),
    ],
)
def test_sizes_far_beyond_the_supported_are_refused_with_the_limit(over, match):
    with pytest.raises(InputError, match=match):
        instance_from_dict(raw(**over))


def test_a_plan_or_a_scenario_given_as_the_instance_is_named(tmp_path):
    from tests.test_plan import MODEL_PLAN

    p = tmp_path / "p.json"
    p.write_text(json.dumps(MODEL_PLAN))
    with pytest.raises(InputError, match=r"instance = '.*p\.json': looks like a plan, not a CP instance"):
        load_instance(p)
    p.write_text(json.dumps({"sns": [], "num_sns": 3}))
    with pytest.raises(InputError, match="looks like a scenario file"):
        load_instance(p)
    d = raw()
    del d["bs"]
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bs = None: required field is missing in .*p\.json"):
        load_instance(p)
