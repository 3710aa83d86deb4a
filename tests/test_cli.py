"""The command line: outputs, exit statuses, one-line errors."""

from __future__ import annotations

import json

import pytest

from seamless.cli import main
from tests.test_plan import MODEL_PLAN

SMALL = {"area_x": 3000.0, "area_y": 3000.0, "num_sns": 120}


@pytest.fixture()
def small_config(tmp_path):
    p = tmp_path / "config.json"
    p.write_text(json.dumps(SMALL))
    return p


def test_scenario_writes_files_and_json(tmp_path, small_config, capsys):
    out = tmp_path / "sc"
    assert main(["scenario", "--config", str(small_config), "--seed", "3", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("r_g2u", "r_u2u", "r_u2b", "num_cps", "num_uavs", "hover_total"):
        assert key in summary
    assert summary["num_sns"] == 120
    assert (out / "scenario.png").read_bytes()[:4] == b"\x89PNG"
    inst = json.loads((out / "instance.json").read_text())
    assert len(inst["cps"]) == summary["num_cps"] and inst["num_uavs"] == summary["num_uavs"]
    assert inst["source"]["seed"] == 3 and inst["source"]["beta_0_db"] == -40.0
    # the scenario file it wrote reads back as a config with its SNs, giving the same instance
    out2 = tmp_path / "sc2"
    assert main(["scenario", "--config", str(out / "scenario.json"), "--seed", "3", "--out", str(out2)]) == 0
    assert json.loads((out2 / "instance.json").read_text()) == inst


def test_verify_exit_statuses(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    inst.write_text(json.dumps({
        "bs": [0.0, 0.0], "num_uavs": 2, "r_u2u": 3350.0, "r_u2b": 3425.0, "v_max": 30.0,
        "d_safe": 30.0, "cps": [{"xy": [1200.0, 800.0], "hover": 23.5, "uav": 0}],
    }))
    good = tmp_path / "good.json"
    good.write_text(json.dumps(MODEL_PLAN))
    assert main(["verify", str(inst), str(good), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["feasible"] is True and rep["violations"] == []
    assert set(rep["margins"]) >= {"u2b", "u2u", "d_safe", "speed", "data"}

    slow = json.loads(json.dumps(MODEL_PLAN))
    slow["collect"][0]["end"] = 40.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(slow))
    assert main(["verify", str(inst), str(bad), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    (v,) = rep["violations"]
    assert v["kind"] == "data" and v["uavs"] == [0] and v["amount"] == pytest.approx(7.537)
    assert set(v) >= {"kind", "t", "uavs", "amount"}

    wrong = json.loads(json.dumps(MODEL_PLAN))
    wrong["collect"][0]["cp"] = 7
    ugly = tmp_path / "ugly.json"
    ugly.write_text(json.dumps(wrong))
    assert main(["verify", str(inst), str(ugly)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "collect[0].cp = 7" in err


def test_plot_instance_and_plan(tmp_path, small_config):
    out = tmp_path / "sc"
    assert main(["scenario", "--config", str(small_config), "--out", str(out)]) == 0
    png = tmp_path / "inst.png"
    assert main(["plot", str(out / "instance.json"), "--scenario", str(out / "scenario.json"), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_bad_input_is_one_line_and_status_2(tmp_path, capsys):
    cfg = tmp_path / "typo.json"
    cfg.write_text(json.dumps({"num_snss": 10}))
    assert main(["scenario", "--config", str(cfg), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "num_snss" in err
    with pytest.raises(SystemExit) as exc:
        main(["scenario", "--seed", "x"])
    assert exc.value.code == 2


@pytest.mark.parametrize("cmd", ["scenario", "verify", "plot"])
def test_every_subcommand_has_help(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0 and "usage" in capsys.readouterr().out
