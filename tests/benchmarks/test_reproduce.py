"""``seamless reproduce`` through the runner (benchmarks/reproduce.py, paper.py, paper_report.py).

The runs use a test-only base (200 SNs on 5 km x 5 km), so that a task takes a
fraction of a second and the instances still need two UAVs.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.config import config_from_dict, load_config
from benchmarks.reproduce import (EXPERIMENTS, PAPER_HEADER, PAPER_TOML, REGION_METHODS, all_jobs, config_toml,
                                  jobs_for, main, paper_config)
from benchmarks.runner import plan_run
from benchmarks.store import ResultStore
from benchmarks.tasks import expand
from seamless.cli import main as cli_main
from seamless.errors import InputError

TINY = {"area_x": 5000.0, "area_y": 5000.0, "num_sns": 200}


def test_grids_and_shared_runs():
    assert len(jobs_for("a", 20)) == 20
    assert len(jobs_for("b", 20)) == 7 * 20
    assert len(jobs_for("c", 20)) == 9 * 20
    assert len(jobs_for("beta", 20, beta_seeds=5)) == 10 * 5 * 2  # -42..-34 dB step 1, and -38.5 dB
    assert len(jobs_for("calibrated", 20)) == 20 + 7 * 20
    assert len([j for j in jobs_for("clustering", 3) if j.kind == "limits"]) == 2 * 3
    # the paper's point is one scenario (one set of task keys) whatever experiment names it
    a = {j.scenario() for j in jobs_for("a", 3)}
    b = {j.scenario() for j in jobs_for("b", 3) if j.value == 1000}
    c = {j.scenario() for j in jobs_for("c", 3) if j.value == 20.0}
    beta = {j.scenario() for j in jobs_for("beta", 3) if j.value == -40.0 and dict(j.overrides)["clustering"] == "kmeans"}
    assert a == b == c == beta and len(a) == 3
    with pytest.raises(InputError):
        jobs_for("nope", 1)
    assert set(EXPERIMENTS) == {"a", "clustering", "b", "c", "beta", "calibrated"}


def test_config_runs_every_scenario_once_with_the_right_methods():
    jobs = all_jobs(["a", "b", "c", "clustering"], 2, grids={"b": [1000, 1200], "c": [20.0, 25.0]})
    cfg = config_from_dict(paper_config(jobs))
    tasks = expand(cfg)
    by_method: dict[str, set] = {}
    for t in tasks:
        by_method.setdefault(t.method, set()).add((t.family, t.recipe["seed"]))
    # a, b@1000 and c@20 are one scenario: kmeans paper point, b@1200, c@25, and the balanced paper point
    assert len(by_method["pmtp"]) == 4 * 2
    assert by_method["pmtp"] == by_method["bound"] == by_method["ttp"] == by_method["cstp"]
    assert {f for f, _ in by_method["clustering-limits"]} == {"paper", "clustering=balanced"}
    assert len(tasks) == 4 * 4 * 2 + 2 * 2
    # the limits alone, without experiment a, run no planner on the k-means paper point
    cfg = config_from_dict(paper_config(all_jobs(["clustering"], 1)))
    planned = {(t.family, t.method) for t in expand(cfg)}
    assert ("paper (limits only)", "clustering-limits") in planned
    assert not any(f == "paper (limits only)" and m != "clustering-limits" for f, m in planned)


def test_paper_toml_is_the_default_command_config():
    text = config_toml(paper_config(all_jobs(EXPERIMENTS, 20, 5)), PAPER_HEADER)
    assert PAPER_TOML.read_text() == text, "regenerate with benchmarks.reproduce.write_paper_toml()"
    assert tomllib.loads(text) == tomllib.loads(config_toml(tomllib.loads(text)))  # the writer round-trips
    tasks = expand(load_config(PAPER_TOML))
    assert len(tasks) == 4 * 560 + 40


def test_options_parse_as_documented(capsys):
    from seamless.cli import build_parser

    args = build_parser().parse_args(["reproduce", "--out", "DIR", "--seeds", "1", "--experiments", "a"])
    assert (str(args.out), args.seeds, args.experiments, args.workers) == ("DIR", 1, ["a"], 2)
    args = build_parser().parse_args(["reproduce", "--experiments", "a,clustering,b,c,beta,calibrated", "--quick"])
    assert args.experiments == list(EXPERIMENTS) and args.quick
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["reproduce", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--out", "--seeds", "--beta-seeds", "--experiments", "--workers", "--quick", "--fresh",
                 "--no-figures", "--scheduler"):
        assert flag in out, flag


@pytest.mark.parametrize("argv, field", [
    (["--seeds", "0"], "--seeds"), (["--seeds", "two"], "--seeds"), (["--workers", "0"], "--workers"),
    (["--experiments", "a,x"], "--experiments"), (["--experiments", ","], "--experiments"), (["--bogus"], "--bogus"),
])
def test_bad_options_are_one_line_and_exit_2(argv, field, capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        cli_main(["reproduce", "--out", str(tmp_path / "r"), *argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("seamless") and "error:" in err[0] and field in err[0], err
    assert not (tmp_path / "r").exists()


def test_out_that_is_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli_main(["reproduce", "--out", str(f), "--seeds", "1", "--experiments", "a"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("seamless reproduce: error: --out") and "is a file" in err[0], err


@pytest.fixture(scope="module")
def tiny_repro(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "r"
    argv = ["--out", str(out), "--seeds", "1", "--experiments", "a,clustering", "--workers", "2", "--no-progress"]
    return out, argv, main(argv, base=TINY)


def test_reproduction_through_the_runner(tiny_repro):
    out, _, df = tiny_repro
    for name in ("runs.csv", "README.md", "summary_a.csv", "timings.csv", "clustering_limits.csv",
                 "fig2_seed0.png", "bench/results.parquet", "bench/config.toml", "bench/run.json"):
        assert (out / name).exists(), name
    # one row per experiment, seed and method, each from the runner's rows (its task key)
    assert len(df) == 2 * 3 and df.feasible.all() and df.key.notna().all()
    res = pd.read_parquet(out / "bench" / "results.parquet")
    assert set(df.key) <= set(res.key) and (res.status == "ok").all()
    assert set(res.method) == {"bound", "pmtp", "ttp", "cstp", "clustering-limits"}
    assert (df.K >= 1).all() and (df.M >= 2).all() and df.certified.all()
    region = df[df.method.isin(REGION_METHODS)]
    assert (region.t_low <= region.completion_time + 1e-6).all()
    for _, r in df.iterrows():
        assert math.isclose(r.completion_time, r.hover_time + r.flight_time, rel_tol=1e-9)
    lim = pd.read_csv(out / "clustering_limits.csv")
    assert sorted(lim.clustering) == ["balanced", "kmeans"]
    assert (lim.K == df.drop_duplicates("clustering").set_index("clustering").loc[lim.clustering, "K"].values).all()
    readme = (out / "README.md").read_text()
    assert "Every plan of every method on every seed and sweep point passed the verifier: **yes**" in readme
    assert "their completion times equal the rows' (checked)" in readme


def test_rerun_resumes_and_gives_identical_numbers(tiny_repro):
    out, argv, df = tiny_repro
    rows = sorted((out / "bench" / "rows").glob("*.parquet"))
    stamps = {p.name: p.stat().st_mtime_ns for p in rows}
    again = main(argv + ["--no-figures"], base=TINY)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "bench" / "rows").glob("*.parquet")} == stamps  # nothing rerun
    pd.testing.assert_frame_equal(df.reset_index(drop=True), again.reset_index(drop=True))
    assert f"0 of {len(rows)} tasks were run by this invocation" in (out / "README.md").read_text()
    # a lost row is the only task that runs again
    rows[0].unlink()
    cfg = load_config(out / "bench" / "config.toml")
    assert len(plan_run(cfg, ResultStore(out / "bench"))[1]) == 1
    third = main(argv + ["--no-figures"], base=TINY)
    pd.testing.assert_frame_equal(df.drop(columns=["wall_s", "bound_s"]).reset_index(drop=True),
                                  third.drop(columns=["wall_s", "bound_s"]).reset_index(drop=True))


def test_a_failed_task_is_a_failure_row(tiny_repro):
    from benchmarks import paper

    out, _, _ = tiny_repro
    res = pd.read_parquet(out / "bench" / "results.parquet")
    res.loc[res.method == "cstp", ["status", "completion_time", "error"]] = ["failed", None, "PlanningError: test"]
    jobs = all_jobs(["a"], 1)
    df = paper.runs_frame(jobs, res, TINY)
    row = df[df.method == "cstp"].iloc[0]
    assert not row.feasible and math.isnan(row.completion_time) and "PlanningError: test" in row.error
    assert len(df) == 3 and df[df.method != "cstp"].feasible.all()  # the failure is a row, not dropped


def test_methods_limited_to_families():
    base = {"name": "t", "time_limit": 10,
            "instances": [{"family": "g", "generator": "generate", "K": [3], "M": [1], "seeds": [0]},
                          {"family": "h", "generator": "generate", "K": [4], "M": [1], "seeds": [0]}],
            "methods": [{"method": "pmtp"}, {"method": "bound", "families": ["h"]}]}
    tasks = expand(config_from_dict(base))
    assert sorted((t.family, t.method) for t in tasks) == [("g", "pmtp"), ("h", "bound"), ("h", "pmtp")]
    base["methods"][1]["families"] = ["nosuch"]
    with pytest.raises(InputError) as err:
        config_from_dict(base)
    assert err.value.field == "methods[1].families"


def test_clustering_limits_needs_a_scenario_instance():
    from seamless.generate import generate_instance
    from seamless.method import get_method, method_names

    assert "clustering-limits" in method_names("bench") and "clustering-limits" not in method_names("plan")
    out = get_method("clustering-limits").run(generate_instance(3, 1, 0))
    assert out.status == "failed" and "not made from a scenario" in out.error


def test_paper_numbers_in_the_committed_results_are_the_runner_s():
    """The committed reproduction was made by the new path: every runs.csv row names a stored task."""
    root = Path(__file__).resolve().parents[2] / "results" / "reproduction"
    runs = pd.read_csv(root / "runs.csv")
    res = pd.read_parquet(root / "bench" / "results.parquet", columns=["key", "method", "completion_time"])
    merged = runs.merge(res, on="key", suffixes=("", "_row"))
    assert len(merged) == len(runs) and (merged.method == merged.method_row).all()
    assert ((merged.completion_time - merged.completion_time_row).abs() < 1e-9).all()
