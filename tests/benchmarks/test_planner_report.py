"""benchmarks/planner_report.py on hand-made rows."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from benchmarks.planner_report import planner_table, reference_table, set_means, write_planner_report


def _row(inst, fam, label, T=None, lower=None, first=None, wall=30.0):
    extra = None if first is None else json.dumps({"first_plan": {"completion_time": first[0], "wall_s": first[1]},
                                                   "improvements": 3, "iterations": 50})
    return {"instance": inst, "family": fam, "K": 5, "M": 2, "label": label, "completion_time": T,
            "lower_bound": lower, "wall_s": wall, "extra": extra, "load_1m": 1.0}


@pytest.fixture
def rows():
    r = [_row("a", "fam", "pmtp", 100.0), _row("a", "fam", "t_low", lower=80.0),
         _row("a", "fam", "p1-joint", 75.0, first=(100.0, 0.2)), _row("a", "fam", "p1-region", 90.0, first=(100.0, 0.3)),
         _row("b", "fam", "pmtp", 200.0), _row("b", "fam", "t_low", lower=150.0),
         _row("b", "fam", "p1-joint", None), _row("b", "fam", "p1-region", 180.0, first=(200.0, 1.5)),
         _row("c", "fam", "pmtp", 50.0)]  # c: the P1 runs have not run yet
    return pd.DataFrame(r)


def test_changes_and_means_over_every_instance_that_ran(rows):
    tab = planner_table(rows).set_index("instance")
    assert tab.loc["a", "p1-joint_change"] == pytest.approx(-0.25)
    assert tab.loc["b", "p1-joint"] == 200.0 and tab.loc["b", "p1-joint_no_plan"]  # no plan: counts at PMTP's time
    assert tab.loc["b", "p1-region_first_s"] == 1.5 and tab.loc["a", "p1-joint_improvements"] == 3
    means = set_means(planner_table(rows), {"all": ["fam"]}).iloc[0]
    assert means["instances"] == 2 and means["not_run"] == 1
    assert means["p1-joint_change"] == pytest.approx((-0.25 + 0.0) / 2)
    assert means["p1-joint_no_plan"] == 1 and means["p1-joint_above_pmtp"] == 0
    assert means["p1-region_worst"] == pytest.approx(-0.1) and means["p1-region_first_max_s"] == 1.5


def test_references_take_proven_optima_only(rows):
    gaps = pd.DataFrame([
        {"instance": "a", "label": "milp-region", "upper_bound": 95.0, "gap": 0.0},
        {"instance": "a", "label": "milp-joint", "upper_bound": 70.0, "gap": 0.2},  # not proven
        {"instance": "b", "label": "milp-region", "upper_bound": 190.0, "gap": 0.0}])
    p1p2 = pd.DataFrame([{"instance": "a", "best_T": 88.0}, {"instance": "a", "best_T": 89.0}])
    ref = reference_table(planner_table(rows), gaps, p1p2).set_index("instance")
    assert ref.loc["a", "time_milp_region"] == 88.0 and np.isnan(ref.loc["a", "p2_joint_opt"])
    assert ref.loc["a", "region_best_plan"] == 88.0  # the other methods' plans, not the P1 run's own
    assert ref.loc["a", "p1-region_vs_best"] == pytest.approx(2.0 / 88.0)
    assert ref.loc["a", "joint_best_plan"] == 70.0  # a verified joint stage plan, proven or not
    assert ref.loc["a", "p1-joint_vs_best"] == pytest.approx(5.0 / 70.0)
    assert ref.loc["b", "region_best_plan"] == 190.0 and ref.loc["b", "p1-region_vs_best"] < 0
    assert ref.loc["b", "p1-region_vs_p2_opt"] == pytest.approx(-10.0 / 190.0)


def test_report_files(rows, tmp_path):
    path = write_planner_report(rows, tmp_path, {"all": ["fam"]}, command="x")
    text = path.read_text()
    assert "Made by `x`" in text and "| a |" in text and "-25.0 %" in text
    assert (tmp_path / "planner.csv").exists()


def test_a_label_run_on_some_families_only_does_not_hide_the_others(rows):
    df = rows.assign(method=rows["label"].map({"p1-joint": "p1", "p1-region": "p1"}).fillna(rows["label"]))
    extra = pd.DataFrame([_row("a", "fam", "p1-joint-60s", 70.0, first=(100.0, 0.2)) | {"method": "p1"},
                          _row("z", "other", "pmtp", 10.0) | {"method": "pmtp"},
                          _row("z", "other", "p1-joint", 9.0, first=(10.0, 0.1)) | {"method": "p1"},
                          _row("z", "other", "p1-region", 9.5, first=(10.0, 0.1)) | {"method": "p1"}])
    tab = planner_table(pd.concat([df, extra], ignore_index=True))
    means = set_means(tab, {"fam": ["fam"], "other": ["other"]}).set_index("set")
    assert means.loc["fam", "instances"] == 1  # b has no 60 s run, c no P1 run: neither enters the mean
    assert means.loc["fam", "p1-joint-60s_change"] == pytest.approx(-0.3)
    assert means.loc["other", "instances"] == 1 and pd.isna(means.loc["other", "p1-joint-60s"])


def test_bad_folders_are_one_line_and_exit_2(rows, tmp_path, capsys):
    from benchmarks.planner_report import main
    from benchmarks.report import script_main

    rows.assign(method="x").to_csv(tmp_path / "rows.csv", index=False)
    (tmp_path / "file").write_text("")
    assert script_main(lambda: main([str(tmp_path / "missing"), "--out", str(tmp_path / "o")]), "p") == 2
    assert script_main(lambda: main([str(tmp_path / "rows.csv"), "--out", str(tmp_path / "file" / "o")]), "p") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("p: error: ") for line in err)
