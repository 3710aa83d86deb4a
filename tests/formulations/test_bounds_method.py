"""``seamless bound --problem`` (formulations/bounds/method.py): the problem's strongest bound as a method."""

from __future__ import annotations

import json

import pytest

from formulations.bounds import DEFAULTS
from seamless.cli import main
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import save_instance
from seamless.method import get_method


@pytest.fixture
def inst(tmp_path):
    path = tmp_path / "inst.json"
    save_instance(generate_instance(5, 3, 0), path)
    return path


def test_problem_bound_below_a_verified_joint_plan_and_without_t_low(inst, tmp_path, capsys):
    assert main(["plan", str(inst), "--method", "p1", "--iterations", "20", "--seed", "0", "--out",
                 str(tmp_path / "p1.json"), "--json", "--quiet"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert main(["bound", str(inst), "--problem", "p1-joint", "--time-limit", "20", "--threads", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"problem", "lower_bound", "certified", "parts", "wall_s", "t_low"} <= set(out)
    assert out["problem"] == "p1-joint" and out["certified"]
    assert [p["name"] for p in out["parts"]] == list(DEFAULTS["p1-joint"])  # T_low never enters a joint bound
    assert out["lower_bound"] == max(p["value"] for p in out["parts"] if p["proven"])
    assert 0 < out["lower_bound"] <= plan["completion_time"] + 1e-6
    assert out["t_low"]["certified"]


def test_region_bound_is_at_least_t_low(inst, capsys):
    assert main(["bound", str(inst), "--problem", "p1-region", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["lower_bound"] >= out["t_low"]["t_low"] - 1e-9
    assert main(["bound", str(inst), "--problem", "p1-region"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("p1-region: optimum >= ") and "t-low" in text


def test_flags_of_the_problem_bound_need_problem_and_bad_values_exit_2(inst, capsys):
    assert main(["bound", str(inst), "--threads", "1"]) == 2
    err = capsys.readouterr().err
    assert "--threads" in err and "needs --problem" in err
    assert main(["bound", str(inst), "--problem", "p1-joint", "--time-limit", "-1"]) == 2
    assert "time" in capsys.readouterr().err


def test_a_bench_task_shares_its_limit_among_t_low_and_the_ingredients():
    method = get_method("problem-bound")
    opts = method.options_type(problem="p2-region")
    task = method.task_options(opts, 70.0)
    assert task.threads == 1
    assert task.time_limit == pytest.approx(70.0 / (len(DEFAULTS["p2-region"]) + 1))
    with pytest.raises(InputError, match="problem"):
        method.options_type()


def test_chosen_ingredients_run_alone_and_must_fit_the_problem(inst, capsys):
    assert main(["bound", str(inst), "--problem", "p2-region", "--ingredients", "t-low", "p2-flight-region",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["name"] for p in out["parts"]] == ["t-low", "p2-flight-region"]
    assert out["lower_bound"] >= out["t_low"]["t_low"] - 1e-9
    assert main(["bound", str(inst), "--problem", "p1-joint", "--ingredients", "t-low"]) == 2
    assert "not valid for p1-joint" in capsys.readouterr().err
    method = get_method("problem-bound")
    task = method.task_options(method.options_type(problem="p2-region", ingredients=("t-low",)), 60.0)
    assert task.time_limit == pytest.approx(30.0)
