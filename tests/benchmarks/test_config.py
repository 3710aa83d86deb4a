"""Configs: every bad field gets one clear error naming it."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.config import config_from_dict, load_config
from seamless.errors import InputError, UnreadableInput

CONFIGS = Path(__file__).resolve().parents[2] / "benchmarks" / "configs"


def _cfg(**over):
    base = {
        "name": "t", "time_limit": 10,
        "instances": [{"family": "g", "generator": "generate", "K": [3], "M": [1], "seeds": [0]}],
        "methods": [{"method": "pmtp"}, {"method": "stage-milp", "options": {"flow": "single"}}],
    }
    base.update(over)
    return base


@pytest.mark.parametrize("name", ["default", "tiny", "paper", "gaps", "agreement", "planner", "scale", "scale_milp", "solvers"])
def test_shipped_configs_load(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    assert cfg.name == name and cfg.methods and cfg.instances


def test_good_config():
    cfg = config_from_dict(_cfg())
    assert [m.label for m in cfg.methods] == ["pmtp", "stage-milp"]
    assert cfg.methods[1].time_limit == 10.0


@pytest.mark.parametrize("over, field", [
    ({"time_limit": -5}, "time_limit"),
    ({"methods": [{"method": "pmtp", "time_limit": -1}]}, "methods[0].time_limit"),
    ({"methods": [{"method": "nosuch"}]}, "methods[0].method"),
    ({"methods": [{"method": "stage-milp", "options": {"flow": "triple"}}]}, "methods[0].options.flow"),
    ({"methods": [{"method": "stage-milp", "options": {"bogus": 1}}]}, "methods[0].options.bogus"),
    ({"methods": [{"method": "stage-milp", "options": {"cuts": "yes"}}]}, "methods[0].options.cuts"),
    ({"colour": "red"}, "colour"),
    ({"instances": [{"family": "g", "generator": "nosuch"}]}, "instances[0].generator"),
    ({"instances": [{"family": "g", "generator": "generate", "K": [-1], "M": [1]}]}, "instances[0].K"),
    ({"instances": [{"family": "g", "generator": "generate", "K": [3], "M": [1], "params": {"fill": 2.0}}]},
     "instances[0].params.fill"),
    ({"instances": [{"family": "s", "generator": "scenario", "params": {"num_sns": -4}}]},
     "instances[0].params.num_sns"),
    ({"instances": [{"family": "s", "generator": "scenario", "sweep": {"nosuch": [1, 2]}}]},
     "instances[0].sweep.nosuch"),
    ({"instances": [{"family": "f", "files": ["does/not/exist.json"]}]}, "instances[0].files"),
    ({"report": {"reference": "nobody"}}, "report.reference"),
    ({"repetitions": 0}, "repetitions"),
])
def test_bad_fields_are_named(over, field):
    with pytest.raises(InputError) as err:
        config_from_dict(_cfg(**over))
    assert err.value.field == field, str(err.value)


def test_unreadable_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = [unclosed")
    with pytest.raises(UnreadableInput):
        load_config(p)


def test_yaml_is_accepted(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("name: y\ninstances:\n- {family: g, generator: generate, K: [3], M: [1]}\nmethods:\n- {method: ttp}\n")
    assert load_config(p).methods[0].method == "ttp"
