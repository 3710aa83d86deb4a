"""The command line: outputs, exit statuses, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seamless.cli import main
from tests.test_plan import MODEL_PLAN

SMALL = {"area_x": 3000.0, "area_y": 3000.0, "num_sns": 120}
MODEL_INSTANCE = {  # docs/model.md section 4's example instance
    "bs": [0.0, 0.0], "num_uavs": 2, "r_u2u": 3350.0, "r_u2b": 3425.0, "v_max": 30.0,
    "d_safe": 30.0, "cps": [{"xy": [1200.0, 800.0], "hover": 23.5, "uav": 0}],
}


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
    inst.write_text(json.dumps(MODEL_INSTANCE))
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


@pytest.mark.parametrize("cmd", ["scenario", "verify", "plot", "generate"])
def test_every_subcommand_has_help(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0 and "usage" in capsys.readouterr().out


# -- issue 11 ---------------------------------------------------------------------------------
def _generate_recipes():
    """Every distinct recipe of the bench configs' 'generate' generator, with the name the runner gives it."""
    import glob

    from benchmarks.config import load_config
    from benchmarks.tasks import expand

    seen = {}
    for cfg in sorted(glob.glob("benchmarks/configs/*.toml")):
        for t in expand(load_config(cfg)):
            if t.recipe["generator"] == "generate":
                seen[json.dumps(t.recipe, sort_keys=True)] = t.recipe
    return list(seen.values())


def test_generate_makes_the_bench_configs_instances(tmp_path, capsys):
    from benchmarks.tasks import make_instance

    recipes = _generate_recipes()
    assert len(recipes) >= 10
    # no config sets the generator's options yet: one recipe that sets them all
    recipes.append({"generator": "generate", "K": 4, "M": 2, "seed": 7, "name": "gen-k4-m2-s7", "params": {
        "r_u2u": 2000.5, "r_u2b": 2500.25, "v_max": 12.5, "d_safe": 10.0, "hover": [1.0, 2.0], "fill": 0.5}})
    flags = {"r_u2u": "--r-u2u", "r_u2b": "--r-u2b", "v_max": "--v-max", "d_safe": "--d-safe", "fill": "--fill"}
    for r in recipes:
        argv = ["generate", "--k", str(r["K"]), "--m", str(r["M"]), "--seed", str(r["seed"])]
        for key, value in r["params"].items():
            argv += ["--hover", *map(str, value)] if key == "hover" else [flags[key], repr(value)]
        out = tmp_path / f"{r['name']}.json"
        assert main(argv + ["--out", str(out)]) == 0
        assert str(out) in capsys.readouterr().out
        assert json.loads(out.read_text()) == make_instance(r, r["name"]).to_dict(), r


def test_generate_writes_out_name_json_by_default(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "--k", "5", "--m", "3", "--seed", "0"]) == 0
    assert capsys.readouterr().out.startswith("wrote out/gen-k5-m3-s0.json (gen-k5-m3-s0: K = 5 CPs, M = 3 UAVs)")
    inst = json.loads((tmp_path / "out" / "gen-k5-m3-s0.json").read_text())
    assert inst["name"] == "gen-k5-m3-s0" and len(inst["cps"]) == 5 and inst["num_uavs"] == 3
    assert main(["generate", "--k", "2", "--m", "1", "--name", "mine"]) == 0
    assert (tmp_path / "out" / "mine.json").is_file()


def test_scenario_honours_the_configs_seed_and_seed_overrides_it(tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({**SMALL, "num_sns": 40, "seed": 3}))
    assert main(["scenario", "--config", str(cfg), "--out", str(tmp_path / "a"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["seed"] == 3
    assert json.loads((tmp_path / "a" / "instance.json").read_text())["source"]["seed"] == 3
    assert main(["scenario", "--config", str(cfg), "--seed", "5", "--out", str(tmp_path / "b"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["seed"] == 5
    # without --seed, the scenario file it wrote (seed 3 inside) gives the same instance again
    assert main(["scenario", "--config", str(tmp_path / "a" / "scenario.json"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "instance.json").read_text() == (tmp_path / "a" / "instance.json").read_text()
    for bad in (-3, "abc"):
        cfg.write_text(json.dumps({**SMALL, "seed": bad}))
        capsys.readouterr()
        assert main(["scenario", "--config", str(cfg), "--seed", "1", "--out", str(tmp_path / "d")]) == 2
        assert f"seed = {bad!r}: expected a non-negative integer" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_scenario_help_says_what_the_seed_does(capsys):
    with pytest.raises(SystemExit):
        main(["scenario", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default: the config's \"seed\", else 0; given, it overrides the config's" in text


@pytest.mark.parametrize("times", ["nan", "inf", "-5", "1e9"])
def test_plot_refuses_instants_outside_the_mission(tmp_path, capsys, times):
    inst = tmp_path / "inst.json"
    inst.write_text(json.dumps(MODEL_INSTANCE))
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(MODEL_PLAN))
    png = tmp_path / "x.png"
    assert main(["plot", str(inst), str(plan), "--out", str(png), "--times", "10", times]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--times = " in err and "within the mission, [0, 71.574] s" in err
    assert not png.exists()
    assert main(["plot", str(inst), str(plan), "--out", str(png), "--times", "0", "71.574"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_plot_of_rings_far_larger_than_the_view_finishes(tmp_path):
    """64 rings of up to 6.4e9 m (the largest supported) around a CP 1.4 m from the BS: matplotlib
    dashed every ring's whole circumference and never finished; only the visible arcs are drawn."""
    import signal

    def hang(*_):
        raise AssertionError("plot did not finish within 60 s")

    inst = tmp_path / "big.json"
    inst.write_text(json.dumps({**MODEL_INSTANCE, "num_uavs": 64, "r_u2u": 1e8, "r_u2b": 1e8,
                                "cps": [{"xy": [1.0, 1.0], "hover": 1.0}]}))
    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(60)
    try:
        assert main(["plot", str(inst), "--out", str(tmp_path / "big.png")]) == 0
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert (tmp_path / "big.png").read_bytes()[:4] == b"\x89PNG"


def test_visible_arcs_of_the_rings():
    from seamless.plotting import _visible_arc

    view = (-10.0, 110.0, -10.0, 110.0)
    assert _visible_arc((0.0, 0.0), 1e9, view) is None  # misses the view
    assert _visible_arc((5000.0, 5000.0), 10.0, view) is None
    around = _visible_arc((50.0, 50.0), 20.0, view)  # centre in view: the whole circle
    assert np.allclose(around[0], around[-1]) and np.allclose(np.hypot(*(around - 50.0).T), 20.0)
    far = _visible_arc((-1e9, 50.0), 1e9 + 50.0, view)  # a huge ring through the view
    assert len(far) <= 20_001 and np.allclose(np.hypot(far[:, 0] + 1e9, far[:, 1] - 50.0), 1e9 + 50.0)
    inside = far[(far[:, 0] >= -10) & (far[:, 0] <= 110) & (far[:, 1] >= -10) & (far[:, 1] <= 110)]
    assert len(inside) > 100  # it crosses the view, finely sampled there
