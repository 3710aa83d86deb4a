"""The report functions: certified intervals and their means, formatting, the shared CI, figures, gap tables.

Every frame here is made by hand, with answers worked out on paper.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from benchmarks import report as R
from benchmarks.store import _frame


def _row(instance, label, method, *, t=None, lo=None, up=None, status="ok", K=4, M=2, assignment="region",
         family="g", wall=1.0):
    gap = None if lo is None or up is None else max(0.0, (up - lo) / up)
    return {"key": f"{instance}-{label}", "config": "c", "family": family, "instance": instance, "K": K, "M": M,
            "instance_seed": 0, "method": method, "label": label, "options": json.dumps({}), "time_limit_s": 60.0,
            "repetition": 0, "status": status, "solver_status": status, "completion_time": t, "lower_bound": lo,
            "upper_bound": up if up is not None else t, "gap": gap, "nodes": None, "wall_s": wall,
            "task_wall_s": wall, "error": None, "finished_utc": "2026-01-01T00:00:00Z", "load_1m": 1.0,
            "recipe": "{}", "extra": "{}", "trace": "[]", "settings": json.dumps({"assignment": assignment})}


@pytest.fixture
def frame():
    """Three instances: A proven (100), B open [90, 110], C without the reference (T_low 80, PMTP 100)."""
    rows = [
        _row("A", "milp", "stage-milp", t=100.0, lo=100.0, up=100.0), _row("A", "bound", "bound", lo=95.0),
        _row("A", "pmtp", "pmtp", t=100.0), _row("A", "ttp", "ttp", t=150.0),
        _row("B", "milp", "stage-milp", t=110.0, lo=90.0, up=110.0, status="timeout"),
        _row("B", "bound", "bound", lo=90.0), _row("B", "pmtp", "pmtp", t=121.0), _row("B", "ttp", "ttp", t=99.0),
        _row("C", "bound", "bound", lo=80.0), _row("C", "pmtp", "pmtp", t=100.0), _row("C", "ttp", "ttp", t=120.0),
    ]
    return _frame(rows)


def test_certified_interval_and_excess(frame):
    gt = R.gap_table(frame, "milp").set_index("instance")
    assert list(gt.interval_from) == ["reference", "reference", "T_low + plans"]
    # C: no reference, so [T_low, best region stage plan] = [80, 100] (TTP is not a region stage plan)
    assert (gt.loc["C", "lower"], gt.loc["C", "upper"]) == (80.0, 100.0)
    assert gt.loc["C", "gap"] == pytest.approx(0.2)
    # PMTP on B: 121 against [90, 110] -> [(121 - 110) / 110, (121 - 90) / 90] = [0.1, 0.3444...]
    assert gt.loc["B", "pmtp_vs_upper"] == pytest.approx(0.1)
    assert gt.loc["B", "pmtp_vs_lower"] == pytest.approx(31 / 90)
    assert gt.loc["C", "pmtp_vs_upper"] == 0.0 and gt.loc["C", "pmtp_vs_lower"] == pytest.approx(0.25)


def test_excess_means_cover_every_instance(frame):
    gt = R.gap_table(frame, "milp")
    m = R.excess_means(gt, ["pmtp", "ttp"]).set_index("label")
    # PMTP: low ends 0, 0.1, 0; high ends 0, 31/90, 0.25 -- over all three instances, not the proven one only
    assert m.loc["pmtp", "instances"] == 3 and m.loc["pmtp", "closed"] == 1
    assert m.loc["pmtp", "mean_low"] == pytest.approx(0.1 / 3)
    assert m.loc["pmtp", "mean_high"] == pytest.approx((31 / 90 + 0.25) / 3)
    assert m.loc["pmtp", "worst_low"] == pytest.approx(0.1) and m.loc["pmtp", "worst_high"] == pytest.approx(31 / 90)
    # TTP (joint): below the region optimum on B is a negative excess, [99/110 - 1, 99/90 - 1]
    assert m.loc["ttp", "mean_low"] == pytest.approx((0.5 + (99 / 110 - 1) + 0.2) / 3)
    # T_low below the optimum: [(L - T_low) / L, (U - T_low) / U] = A [0.05, 0.05], B [0, 20/110], C [0, 0.2]
    assert m.loc["T_low (below)", "mean_low"] == pytest.approx(0.05 / 3)
    assert m.loc["T_low (below)", "mean_high"] == pytest.approx((0.05 + 20 / 110 + 0.2) / 3)


def test_a_joint_reference_gets_no_t_low_interval(frame):
    frame.loc[frame.label == "milp", "settings"] = json.dumps({"assignment": "joint"})
    gt = R.gap_table(frame, "milp").set_index("instance")
    assert gt.loc["C", "interval_from"] is None and math.isnan(gt.loc["C", "lower"])
    assert R.excess_means(gt.reset_index(), ["pmtp"]).set_index("label").loc["pmtp", "instances"] == 2


def test_report_shows_interval_means_and_one_time_profile_per_problem(frame, tmp_path):
    extra = [_row(i, "joint", "stage-milp", t=t, lo=t, up=t, assignment="joint") for i, t in (("A", 95.0), ("B", 100.0))]
    extra += [_row(i, "p1", "time-milp", t=t, lo=None, up=t) for i, t in (("A", 98.0), ("B", 105.0))]
    df = _frame(frame.to_dict("records") + extra)
    path = R.write_report(tmp_path, df, name="t", reference="milp")
    text = path.read_text()
    assert "Means over every instance with a certified interval (3 of 3" in text
    assert "| pmtp | 3 | 1 | 0 | 3.33 to 19.81 % | 10.00 to 34.44 % |" in text
    assert "On the" not in text  # no mean over the proven instances only
    assert (tmp_path / "profile_time_p2-region.png").exists() and (tmp_path / "profile_time_p2-joint.png").exists()
    assert R.problem_of(df, "p1") == "p1-region" and R.problem_of(df, "joint") == "p2-joint"


def test_fmt_and_md_table():
    assert R.fmt(0.00063, 3, True) == "0.063 %"
    assert R.fmt(-1e-12, 2, True) == "0.00 %" and R.fmt(-0.0001, 1) == "0.0"
    assert R.fmt(0.172, 2, True) == "17.20 %"
    assert R.fmt(None) == R.fmt(math.nan) == R.fmt(pd.NA) == "n/a"
    assert R.fmt(True) == "yes" and R.fmt(np.bool_(False)) == "NO"
    lines = R.md_table(pd.DataFrame({"a": ["x"], "b": [0.5], "c": [math.nan]}), [("a", "A", None), ("b", "B", 1, True),
                                                                                 ("c", "C", 2)])
    assert lines == ["| A | B | C |", "| --- | --- | --- |", "| x | 50.0 % | n/a |"]


def test_ci95_is_the_t_interval():
    assert R.ci95([1.0, 2.0, 3.0]) == pytest.approx(4.302652729911275 / math.sqrt(3))
    assert math.isnan(R.ci95([5.0])) and math.isnan(R.ci95([]))
    assert R.ci95([1.0, math.nan, 3.0]) == pytest.approx(12.706204736174707 * math.sqrt(2) / math.sqrt(2))


def test_figures_give_every_line_its_own_style(tmp_path):
    labels = [f"m{i}" for i in range(10)]
    styles = R.line_styles(labels)
    assert len({(s["color"], s["marker"], str(s["linestyle"])) for s in styles.values()}) == 10
    data = pd.DataFrame([{"x": x, "label": lab, "mean": 10.0 + x, "ci95": 1.0} for lab in labels for x in (1, 2, 3)])
    ax = R.plot_lines(data, "x", title="ten identical lines")
    xs = [tuple(c.lines[0].get_xdata()) for c in ax.containers if c.get_label() in labels]  # error-bar lines
    assert len(set(xs)) == 10  # shifted sideways: no two lines on top of each other
    legend = ax.get_legend()
    assert legend is not None and legend.get_bbox_to_anchor().transformed(ax.transAxes.inverted()).x0 > 1  # outside
    R.plot_lines(data, "x", path=tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
