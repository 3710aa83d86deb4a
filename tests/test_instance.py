"""CP instances: JSON form and validation (MODEL.md section 4)."""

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
