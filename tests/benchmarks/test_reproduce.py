"""Tests of the reproduction script (benchmarks/reproduce.py) on a tiny configuration.

200 SNs on 5 km x 5 km (a test-only base), so that a run takes a fraction of a
second and the instances still need two UAVs.
"""

from __future__ import annotations

import math

import pandas as pd
import pytest

from benchmarks.reproduce import EXPERIMENTS, REGION_METHODS, jobs_for, main, run_one
from seamless.scenario import ScenarioParams

TINY = {"area_x": 5000.0, "area_y": 5000.0, "num_sns": 200}
TIMING_COLUMNS = ("wall_s", "build_s", "bound_s")


def _numbers(res: dict) -> dict:
    """A run's result without its timings."""
    inst = {k: v for k, v in res["instance"].items() if k not in TIMING_COLUMNS}
    methods = [{k: v for k, v in m.items() if k not in TIMING_COLUMNS} for m in res["methods"]]
    return {"instance": inst, "methods": methods}


@pytest.fixture(scope="module")
def tiny_runs() -> dict[int, dict]:
    return {seed: run_one(ScenarioParams(**TINY), seed) for seed in (0, 1)}


def test_every_method_verified_and_bounded(tiny_runs):
    for seed, res in tiny_runs.items():
        inst = res["instance"]
        assert inst["M"] >= 2, "the tiny configuration should still need a relay"
        assert inst["certified"]
        assert [m["method"] for m in res["methods"]] == ["ttp", "cstp", "pmtp"]
        for m in res["methods"]:
            assert m["feasible"], (seed, m)
            assert m["error"] == ""
            assert m["completion_time"] > 0
            assert math.isclose(m["completion_time"], m["hover_time"] + m["flight_time"], rel_tol=1e-9)
            if m["method"] in REGION_METHODS:  # T_low bounds region assignment only (TTP is joint)
                assert inst["t_low"] <= m["completion_time"] + 1e-6, (seed, m["method"])


def test_rerun_gives_identical_numbers(tiny_runs):
    again = run_one(ScenarioParams(**TINY), 0)
    assert _numbers(again) == _numbers(tiny_runs[0])


def test_grids_and_shared_runs():
    assert len(jobs_for("a", 20)) == 20
    assert len(jobs_for("b", 20)) == 7 * 20
    assert len(jobs_for("c", 20)) == 9 * 20
    assert len(jobs_for("beta", 20, beta_seeds=5)) == 10 * 5 * 2  # -42..-34 dB step 1, and -38.5 dB
    assert len(jobs_for("calibrated", 20)) == 20 + 7 * 20
    # the paper's point is one run whatever experiment names it
    a = {j.key() for j in jobs_for("a", 3)}
    b = {j.key() for j in jobs_for("b", 3) if j.value == 1000}
    c = {j.key() for j in jobs_for("c", 3) if j.value == 20.0}
    beta = {j.key() for j in jobs_for("beta", 3) if j.value == -40.0 and dict(j.overrides)["clustering"] == "kmeans"}
    assert a == b == c == beta
    with pytest.raises(ValueError):
        jobs_for("nope", 1)
    assert set(EXPERIMENTS) == {"a", "clustering", "b", "c", "beta", "calibrated"}


def test_main_writes_outputs_and_reruns_identically(tmp_path):
    argv = ["--out", str(tmp_path / "r"), "--seeds", "2", "--experiments", "a,b", "--workers", "2"]
    grids = {"b": [100, 200]}
    df = main(argv, base=TINY, grids=grids)
    out = tmp_path / "r"
    for name in ("runs.csv", "README.md", "summary_a.csv", "summary_vs_num_sns.csv", "timings.csv",
                 "fig2_seed0.png", "vs_num_sns.png"):
        assert (out / name).exists(), name
    assert len(df) == (2 + 2 * 2) * 3  # (a: 2 seeds, b: 2 values x 2 seeds) x 3 methods
    assert df.feasible.all()
    region = df[df.method.isin(REGION_METHODS)]
    assert (region.t_low <= region.completion_time + 1e-6).all()
    readme = (out / "README.md").read_text()
    assert "Every plan of every method on every seed and sweep point passed the verifier: **yes**" in readme

    # a fresh recomputation (cache ignored) gives the same numbers
    df2 = main(argv + ["--fresh", "--no-figures"], base=TINY, grids=grids)
    cols = [c for c in df.columns if c not in TIMING_COLUMNS]
    pd.testing.assert_frame_equal(df[cols].reset_index(drop=True), df2[cols].reset_index(drop=True))
    # and so does reading it back from the cache
    df3 = main(argv + ["--no-figures"], base=TINY, grids=grids)
    pd.testing.assert_frame_equal(df[cols].reset_index(drop=True), df3[cols].reset_index(drop=True))


def test_planning_error_becomes_a_failure_row(monkeypatch):
    import heuristics.base as base
    from benchmarks.reproduce import Job, rows_for

    real = base.run_method

    def flaky(name, instance, **kw):
        if name == "cstp":
            raise base.PlanningError("no safe sweep (test)")
        return real(name, instance, **kw)

    monkeypatch.setattr(base, "run_method", flaky)
    params = ScenarioParams(**TINY)
    res = run_one(params, 0)
    by = {m["method"]: m for m in res["methods"]}
    assert not by["cstp"]["feasible"] and "PlanningError: no safe sweep (test)" in by["cstp"]["error"]
    assert by["ttp"]["feasible"] and by["pmtp"]["feasible"]
    job = Job("a", "paper", None, 0, tuple(TINY.items()))
    df = rows_for([job], {job.key(): res})
    row = df[df.method == "cstp"].iloc[0]
    assert not row.feasible and math.isnan(row.completion_time) and "PlanningError" in row.error
    assert len(df) == 3  # the failure is a row, not dropped
