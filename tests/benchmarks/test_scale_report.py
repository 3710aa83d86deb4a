"""The certified intervals of the four problems, on hand-made rows whose answers are known."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from benchmarks.scale_report import excess, interval_means, prices, problem_intervals, row_problems


def _row(label, method, *, T=None, L=None, assignment="region", plan_problem=None, bound_problem=None):
    return {"instance": "i", "family": "f", "K": 5, "M": 2, "recipe": "r", "label": label, "method": method,
            "completion_time": T, "lower_bound": L, "status": "ok", "options": json.dumps({"assignment": assignment}),
            "plan_problem": plan_problem, "bound_problem": bound_problem}


def test_bounds_go_down_the_inclusions_and_plans_up():
    df = pd.DataFrame([
        _row("t_low", "bound", L=90.0),                                  # p1-region bound (eq. 28)
        _row("pmtp", "pmtp", T=110.0),                                   # a p2-region plan
        _row("milp", "stage-milp", T=105.0, L=100.0),                    # p2-region plan and bound
        _row("joint", "stage-milp", T=104.0, L=95.0, assignment="joint"),  # p2-joint plan and bound
        _row("p1", "p1", T=80.0, assignment="joint"),                    # a p1-joint plan
        _row("nb", "bound", L=70.0, bound_problem="p1-joint"),           # a p1-joint bound (holds everywhere)
    ])
    iv = problem_intervals(df).set_index("problem")
    assert (iv.loc["p2-region", "L"], iv.loc["p2-region", "U"]) == (100.0, 105.0)
    assert (iv.loc["p2-joint", "L"], iv.loc["p2-joint", "U"]) == (95.0, 104.0)  # T_low does not bound joint plans
    assert (iv.loc["p1-region", "L"], iv.loc["p1-region", "U"]) == (90.0, 105.0)  # the stage plan is a P1 plan
    assert (iv.loc["p1-joint", "L"], iv.loc["p1-joint", "U"]) == (70.0, 80.0)
    ex = excess(iv.reset_index(), df).set_index("problem")
    assert ex.loc["p2-region", "excess_lo"] == pytest.approx(5 / 105) and ex.loc["p2-region", "excess_hi"] == 0.1
    pr = prices(iv.reset_index()).iloc[0]
    # stages, region: [max(0, 100 - 105), 105 - 90] / 105; region division, P1: [max(0, 90 - 80), 105 - 70] / 105
    assert (pr["stages_region_lo"], pr["stages_region_hi"]) == pytest.approx((0.0, 15 / 105))
    assert (pr["region_p1_lo"], pr["region_p1_hi"]) == pytest.approx((10 / 105, 35 / 105))


def test_old_rows_get_their_problems_from_the_method():
    assert row_problems(_row("x", "ttp", T=1.0)) == ("p1-joint", None)
    assert row_problems(_row("x", "time-milp", T=1.0, L=0.5, assignment="joint")) == ("p1-joint", None)
    assert row_problems(_row("x", "stage-milp", T=1.0, L=0.5, assignment="joint")) == ("p2-joint", "p2-joint")


def test_means_cover_every_instance_or_say_none():
    assert interval_means(pd.Series([0.1, 0.3]), pd.Series([0.2, 0.4]))[:3] == pytest.approx((0.2, 0.3, 2))
    lo, hi, both, n = interval_means(pd.Series([0.1, 0.3]), pd.Series([0.2, None]))
    assert lo == pytest.approx(0.2) and hi is None and (both, n) == (1, 2)


def test_ingredients_alone_and_the_report_names_both_sets(tmp_path):
    from benchmarks.scale_report import ingredients, write_scale_report

    def pb(inst, parts, problem="p1-joint"):
        r = _row(f"bound-{problem}", "problem-bound", L=max(v for _, v, ok in parts if ok), bound_problem=problem)
        r["instance"] = inst
        r["settings"] = json.dumps({"problem": problem})
        r["extra"] = json.dumps({"parts": [{"name": n, "value": v, "proven": ok, "wall_s": 1.0}
                                           for n, v, ok in parts]})
        return r

    rows = [pb("i", [("lp", 10.0, True), ("tours", 30.0, True)]), pb("j", [("lp", 12.0, True), ("tours", 5.0, False)]),
            _row("p1", "p1", T=40.0, assignment="joint") | {"instance": "i"},
            _row("p1", "p1", T=50.0, assignment="joint") | {"instance": "j"},
            _row("p1", "p1", T=60.0, assignment="joint") | {"instance": "k"},
            pb("k", [("flight", 45.0, True)], problem="p2-region")]  # a P2 bound everywhere: not a P1 bound
    ing = ingredients(pd.DataFrame(rows)[lambda d: d["label"] == "bound-p1-joint"]).set_index("ingredient")
    assert ing.loc["lp", "proven"] == 2 and ing.loc["lp", "mean"] == pytest.approx(11.0)
    assert ing.loc["tours", "proven"] == 1 and pd.isna(ing.loc["tours", "mean"])  # not proven everywhere: no mean
    assert ing.loc["lp", "largest"] == 1 and ing.loc["tours", "largest"] == 1
    text = write_scale_report(tmp_path, [pd.DataFrame(rows).assign(recipe="r")]).read_text()
    assert "means over all 3 instances" in text and "where a problem bound for it ran" in text
    # p1-joint is judged on the 2 instances its bound ran on: [30, 40] and [12, 50], gaps 25 % and 76 %
    assert "p1-joint: mean certified gap 50.50 % over 2 instances" in text


def test_main_pools_only_the_first_folders_instances(tmp_path):
    from benchmarks.scale_report import main

    first = pd.DataFrame([_row("t_low", "bound", L=90.0), _row("pmtp", "pmtp", T=110.0)])
    other = pd.DataFrame([_row("p1", "p1", T=100.0), _row("p1", "p1", T=50.0) | {"instance": "elsewhere"}])
    first.to_csv(tmp_path / "a.csv", index=False)
    other.to_csv(tmp_path / "b.csv", index=False)
    assert main([str(tmp_path / "a.csv"), "--also", str(tmp_path / "b.csv"), "--out", str(tmp_path / "out")]) == 0
    iv = pd.read_csv(tmp_path / "out" / "intervals.csv")
    assert set(iv["instance"]) == {"i"}
    assert iv.set_index("problem").loc["p1-region", "U"] == 100.0  # the pooled P1 plan of the same instance
