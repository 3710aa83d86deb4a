"""Plans and stage plans: JSON form, reading, conversion (docs/model.md sections 5-6)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seamless.errors import UnreadableInput
from seamless.instance import instance_from_dict
from seamless.plan import Stage, StagePlan, load_plan, plan_times, save_plan
from seamless.verify import verify

INSTANCE = instance_from_dict(
    {
        "bs": [0.0, 0.0], "num_uavs": 2, "r_u2u": 3350.0, "r_u2b": 3425.0, "v_max": 30.0,
        "d_safe": 30.0, "cps": [{"xy": [1200.0, 800.0], "hover": 23.5, "uav": 0}],
    }
)
MODEL_PLAN = {
    "method": "hand",
    "assignment": "region",
    "uavs": [
        {"t": [0.0, 24.037, 47.537, 71.574], "xy": [[600, 400], [1200, 800], [1200, 800], [600, 400]]},
        {"t": [0.0, 71.574], "xy": [[300, 200], [300, 200]]},
    ],
    "collect": [{"uav": 0, "cp": 0, "start": 24.037, "end": 47.537}],
    "completion_time": 71.574,
}


def write(tmp_path, obj, name="plan.json"):
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return p


def test_model_plan_reads_round_trips_and_is_feasible(tmp_path):
    plan = load_plan(write(tmp_path, MODEL_PLAN), INSTANCE)
    assert verify(INSTANCE, plan).feasible
    save_plan(plan, tmp_path / "again.json")
    again = load_plan(tmp_path / "again.json", INSTANCE)
    assert again.to_dict() == plan.to_dict()
    times = plan_times(plan)
    assert times.hover_time == pytest.approx(23.5) and times.flight_time == pytest.approx(71.574 - 23.5)


def test_stage_plan_converts_with_the_same_completion_time(tmp_path):
    # stage 1: UAV 0 at the CP, UAV 1 near the BS; stage 2: both back near the BS (motion only)
    sp = StagePlan(
        (
            Stage(np.array([[1200.0, 800.0], [300.0, 200.0]]), ((0, 0),), ((0, 1), (1, 2))),
            Stage(np.array([[600.0, 400.0], [300.0, 200.0]]), (), ((0, 1), (1, 2))),
        ),
        method="hand",
    )
    T = 23.5 + 2 * np.hypot(600, 400) / 30.0
    assert sp.completion_time(INSTANCE) == pytest.approx(T)
    plan = sp.to_plan(INSTANCE)
    assert plan.completion_time == pytest.approx(T)
    assert [c.start for c in plan.collect] == [0.0]
    report = verify(INSTANCE, sp)
    assert report.feasible and report.completion_time == pytest.approx(T)
    save_plan(sp, tmp_path / "sp.json")
    again = load_plan(tmp_path / "sp.json", INSTANCE)
    assert isinstance(again, StagePlan) and again.to_dict() == sp.to_dict()


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["uavs"].pop(), "the instance has 2 UAVs"),
        (lambda d: d["collect"][0].update(cp=3), r"collect\[0\]\.cp = 3: no such CP"),
        (lambda d: d["collect"][0].update(uav=-1), r"collect\[0\]\.uav = -1: no such UAV"),
        (lambda d: d["uavs"][0]["t"].pop(), r"uavs\[0\]\.t"),
        (lambda d: d["collect"][0].update(end=1.0), r"collect\[0\]\.end = 1\.0: ends before it starts"),
        (lambda d: d["uavs"][1].update(xy=[[1, 2, 3], [0, 0]]), r"uavs\[1\]\.xy\[0\]"),
        (lambda d: d.update(assignment="some"), "assignment = 'some'"),
    ],
)
def test_unreadable_plans(tmp_path, edit, match):
    d = json.loads(json.dumps(MODEL_PLAN))
    edit(d)
    with pytest.raises(UnreadableInput, match=match):
        load_plan(write(tmp_path, d), INSTANCE)


def test_unreadable_stage_plans_and_files(tmp_path):
    with pytest.raises(UnreadableInput, match=r"stages\[0\]\.serve\[0\]\[1\] = 5"):
        load_plan(write(tmp_path, {"stages": [{"xy": [[0, 0], [1, 1]], "serve": [[0, 5]]}]}), INSTANCE)
    with pytest.raises(UnreadableInput, match=r"stages\[0\]\.tree\[0\]"):
        load_plan(write(tmp_path, {"stages": [{"xy": [[0, 0], [1, 1]], "tree": [[0, 3]]}]}), INSTANCE)
    p = tmp_path / "x.json"
    p.write_text("[1, 2")
    with pytest.raises(UnreadableInput, match="malformed JSON"):
        load_plan(p, INSTANCE)


def test_tree_paths():
    from seamless.plan import tree_paths

    # BS 0 - UAV 2 - UAV 1, and UAV 3 straight to the BS
    assert tree_paths([(1, 2), (0, 2), (3, 0)], 3) == [[(2, 1), (0, 2)], [(0, 2)], [(0, 3)]]
    assert tree_paths([(1, 2)], 2) is None  # the BS is cut off


# -- issue 11: wrong shapes are unreadable, never a TypeError ------------------------------------
STAGES = {"stages": [{"xy": [[1200.0, 800.0], [300.0, 200.0]], "serve": [[0, 0]], "tree": [[0, 1], [1, 2]]}]}


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("serve", 7, r"stages\[0\]\.serve = 7: expected a list of \[uav, cp\] pairs"),
        ("serve", None, r"stages\[0\]\.serve = None"),
        ("serve", [[0]], r"stages\[0\]\.serve\[0\] = \[0\]: expected \[uav, cp\]"),
        ("serve", [{"uav": 0}], r"stages\[0\]\.serve\[0\]"),
        ("serve", [["a", 0]], r"stages\[0\]\.serve\[0\]\[0\] = 'a'"),
        ("tree", 5, r"stages\[0\]\.tree = 5: expected a list of \[node, node\] pairs"),
        ("tree", None, r"stages\[0\]\.tree = None"),
        ("tree", [[0, 1, 2]], r"stages\[0\]\.tree\[0\]"),
        ("xy", 7, r"stages\[0\]\.xy = 7: expected a list of points"),
        ("xy", [[1e300, 0.0], [0.0, 0.0]], r"stages\[0\]\.xy\[0\]\[0\] = 1e\+300: beyond the supported 1e\+08 m"),
    ],
)
def test_stage_plans_of_the_wrong_shape_are_unreadable(tmp_path, key, value, match):
    d = json.loads(json.dumps(STAGES))
    d["stages"][0][key] = value
    with pytest.raises(UnreadableInput, match=match):
        load_plan(write(tmp_path, d), INSTANCE)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["uavs"][0].update(t=5), r"uavs\[0\]\.t = 5: expected a list of times"),
        (lambda d: d["uavs"][0].update(xy=None), r"uavs\[0\]\.xy = None: expected a list of points"),
        (lambda d: d.update(collect={}), "collect = {}: expected a list of intervals"),
        (lambda d: d["uavs"][1].update(t=[0.0, 1e300]), r"uavs\[1\]\.t\[1\] = 1e\+300: beyond the supported 1e\+10 s"),
        (lambda d: d["uavs"][1].update(xy=[[1e300, 0], [1e300, 0]]), r"uavs\[1\]\.xy\[0\]\[0\] = 1e\+300"),
    ],
)
def test_timed_plans_of_the_wrong_shape_are_unreadable(tmp_path, edit, match):
    d = json.loads(json.dumps(MODEL_PLAN))
    edit(d)
    with pytest.raises(UnreadableInput, match=match):
        load_plan(write(tmp_path, d), INSTANCE)


def test_an_instance_given_as_the_plan_is_named(tmp_path):
    p = write(tmp_path, INSTANCE.to_dict(), "inst.json")
    with pytest.raises(UnreadableInput, match=r"plan = '.*inst\.json': looks like a CP instance, not a plan"):
        load_plan(p, INSTANCE)


def test_step_collections_runs_of_one_cp_and_empty_runs_dropped():
    from seamless.plan import step_collections

    collect = np.array([[0, -1], [0, 1], [-1, 1], [2, -1]])
    t = np.array([0.0, 1.0, 3.0, 3.0, 5.0])  # step 2 lasts nothing
    got = [(c.uav, c.cp, c.start, c.end) for c in step_collections(collect, t)]
    assert got == [(0, 0, 0.0, 3.0), (1, 1, 1.0, 3.0), (0, 2, 3.0, 5.0)]
