"""The strength benchmark and the gap tables as reports over runner rows; the root bound HiGHS reports."""

from __future__ import annotations

import json

import pytest

from benchmarks import gap_tables, strength
from benchmarks.config import load_config
from benchmarks.store import _frame
from benchmarks.tasks import expand


def _milp_row(family, label, *, root, final, obj, lower, upper, nodes=10, assignment="region", K=8, M=3):
    run = {"variant": "lower", "status": "maxTimeLimit", "objective": obj, "bound": final, "root_bound": root,
           "nodes": nodes, "wall_s": 120.0, "proven_optimal": False, "num_binaries": 100, "num_constraints": 900,
           "gap": (obj - final) / obj}
    extra = {"status": "feasible", "t_low": 600.0, "plan_source": "pmtp", "runs": [run]}
    return {"key": f"{family}-{label}", "config": "strength", "family": family, "instance": f"gen-{family}",
            "K": K, "M": M, "instance_seed": 0, "method": "stage-milp", "label": label, "options": "{}",
            "time_limit_s": 120.0, "repetition": 0, "status": "timeout", "solver_status": "feasible",
            "completion_time": upper, "lower_bound": lower, "upper_bound": upper, "gap": (upper - lower) / upper,
            "nodes": nodes, "wall_s": 121.0, "task_wall_s": 125.0, "error": None,
            "finished_utc": "2026-01-01T00:00:00Z", "load_1m": 2.5, "recipe": "{}", "extra": json.dumps(extra),
            "trace": "[]", "settings": json.dumps({"assignment": assignment}), "env_commit": "abc"}


def test_strength_frame_and_where_the_search_moved_the_bound(tmp_path):
    df = _frame([_milp_row("k8m3s0", "region/plain", root=80.0, final=390.0, obj=860.0, lower=842.0, upper=857.6),
                 _milp_row("k8m3s0", "region/default", root=842.0, final=842.0, obj=857.6, lower=842.0, upper=857.6),
                 _milp_row("k8m3s0", "joint/plain", root=40.0, final=82.0, obj=853.8, lower=82.0, upper=856.1,
                           assignment="joint")])
    s = strength.strength_frame(df)
    assert list(s.columns[:6]) == ["instance", "K", "M", "seed", "mode", "config"]
    row = s[(s["mode"] == "region") & (s["config"] == "plain")].iloc[0]
    assert (row.root_bound, row.milp_bound, row.incumbent, row.lower, row.upper) == (80.0, 390.0, 860.0, 842.0, 857.6)
    moved = strength.search_moves(s)
    assert sorted(zip(moved["mode"], moved["config"])) == [("joint", "plain"), ("region", "plain")]
    text = strength.write_report(tmp_path, s, "python -m benchmarks.strength --report-only").read_text()
    assert "The search moved the bound beyond the root in 2 of 3 runs" in text
    assert (tmp_path / "strength_runner.csv").exists()


def test_strength_config_and_a_part_of_it_share_task_keys():
    cfg = load_config(strength.CONFIG)
    tasks = expand(cfg)
    assert len(tasks) == 44  # the 44 (instance, mode, configuration, limit) rows of results/strength/strength.csv
    assert all(t.options["variants"] == ["lower"] and t.options["time_limit_share"] == 1.0 for t in tasks)
    part = expand(strength._part(cfg, ["k8m2s0", "k8m3s0"]))
    assert {t.key for t in part} <= {t.key for t in tasks} and len(part) == 3 + 8
    with pytest.raises(Exception) as err:
        strength._part(cfg, ["k99m1s0"])
    assert "--families" in str(err.value)


def test_root_bound_is_recorded_and_below_the_final_bound():
    from formulations.solve import solve_stage_milp
    from seamless.generate import generate_instance

    plain = dict(flow="single", cuts=False, symmetry=False, oa_rounds=0, big_m="naive", use_warm_start=False,
                 use_tour_bounds=False, hover_conflict=False)
    res = solve_stage_milp(generate_instance(3, 2, 0), variants=("lower",), time_limit=30, threads=1, refine=False,
                           heuristics=(), **plain)
    run = res.runs[0]
    assert run.proven_optimal and run.root_bound is not None
    # the plain model's root is weak; HiGHS's tree search closes it
    assert run.root_bound < run.bound - 1.0 and run.bound == pytest.approx(run.objective, rel=1e-6)
    assert res.to_dict()["runs"][0]["root_bound"] == run.root_bound


def test_gap_tables_price_of_regions_is_an_interval():
    def row(inst, label, method, t=None, lo=None, up=None, assignment="region"):
        return {"key": f"{inst}{label}", "family": "g", "instance": inst, "K": 4, "M": 2, "method": method,
                "label": label, "status": "ok", "completion_time": t, "lower_bound": lo,
                "upper_bound": up if up is not None else t, "gap": None, "time_limit_s": 60.0, "repetition": 0,
                "wall_s": 1.0, "settings": json.dumps({"assignment": assignment}), "options": "{}"}

    df = _frame([row("A", "bound", "bound", lo=80.0), row("A", "milp-region", "stage-milp", 100.0, 95.0, 100.0),
                 row("A", "milp-joint", "stage-milp", 90.0, 60.0, 90.0, assignment="joint"),
                 row("A", "pmtp", "pmtp", 100.0)])
    gt = gap_tables.gaps_frame(df).iloc[0]
    # [max(0, L_region - U_joint), U_region - L_joint] / U_region = [5, 40] / 100
    assert gt.price_low == pytest.approx(0.05) and gt.price_high == pytest.approx(0.40)
