"""The runner: Dask, resuming after a kill, timeouts with what they had, and the notebooks.

The module's fixture runs the shipped tiny config (``benchmarks/configs/tiny.toml``,
what CI runs) on a 2-worker ``LocalCluster`` once; the notebooks execute on its results.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.config import config_from_dict, load_config
from benchmarks.runner import run_bench
from benchmarks.store import ResultStore
from benchmarks.tasks import expand
from benchmarks.worker import run_task
from seamless.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    rc = cli_main(["bench", str(ROOT / "benchmarks" / "configs" / "tiny.toml"), "--out", str(out), "--workers", "2",
                   "--no-progress"])
    assert rc == 0
    return out


def test_tiny_sweep_on_two_workers(tiny_run):
    df = pd.read_parquet(tiny_run / "results.parquet")
    cfg = load_config(ROOT / "benchmarks" / "configs" / "tiny.toml")
    assert set(df["key"]) == {t.key for t in expand(cfg)}
    assert (df["status"] != "failed").all(), df.loc[df["status"] == "failed", ["label", "error"]]
    # every planner's time is a verified plan's; exact methods sandwich it
    ref = df[df["label"] == "milp-multi"].set_index("instance")
    for _, r in df[df["method"].isin(["pmtp", "cstp", "refine"])].iterrows():
        assert r["completion_time"] >= ref.loc[r["instance"], "lower_bound"] - 1e-6
    assert {"env_python", "env_pyomo", "env_highs", "env_casadi", "env_ipopt_casadi", "env_cpu"} <= set(df.columns)
    assert (tiny_run / "report.md").read_text().count("## ") >= 4
    assert (tiny_run / "results.csv").exists()


def test_bench_report_exports_the_configs_rows(tiny_run, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(tiny_run, out)
    before = pd.read_parquet(out / "results.parquet")
    (out / "results.parquet").unlink()  # a run stopped before its export
    stale = pd.read_parquet(next((out / "rows").glob("*.parquet"))).assign(key="0" * 16)  # no task of the config
    stale.to_parquet(out / "rows" / f"{'0' * 16}.parquet", index=False)
    assert cli_main(["bench-report", str(out)]) == 0
    after = pd.read_parquet(out / "results.parquet")
    assert sorted(after["key"]) == sorted(before["key"])


@pytest.mark.parametrize("notebook", ["solver_comparison", "heuristic_vs_optimum"])
def test_notebooks_execute(tiny_run, notebook):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "benchmarks" / "notebooks" / f"{notebook}.ipynb", as_version=4)
    os.environ["SEAMLESS_RESULTS"] = str(tiny_run)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3",
                       resources={"metadata": {"path": str(ROOT / "benchmarks" / "notebooks")}}).execute()
    finally:
        os.environ.pop("SEAMLESS_RESULTS", None)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors


CHEAP = """
name = "cheap"
time_limit = 30
[[instances]]
family = "g"
generator = "generate"
K = [3, 4]
M = [1, 2]
seeds = [0, 1]
[[methods]]
method = "pmtp"
[[methods]]
method = "bound"
"""


def test_resume_after_kill_redoes_no_finished_task(tmp_path):
    cfg_path = tmp_path / "cheap.toml"
    cfg_path.write_text(CHEAP)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "seamless.cli", "bench", str(cfg_path), "--out", str(out),
                             "--workers", "1", "--no-progress", "--no-report"],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    rows = out / "rows"
    deadline = time.time() + 120
    while time.time() < deadline and (not rows.exists() or len(list(rows.glob("*.parquet"))) < 3):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.stem: p.stat().st_mtime_ns for p in rows.glob("*.parquet")}
    assert 3 <= len(before) < 16, "the run should be killed halfway"
    summary = run_bench(load_config(cfg_path), out, workers=1, progress=False)
    assert summary.total == 16 and summary.skipped == len(before) and summary.ran == 16 - len(before)
    after = {p.stem: p.stat().st_mtime_ns for p in rows.glob("*.parquet")}
    assert all(after[k] == v for k, v in before.items())  # finished rows untouched
    assert len(after) == 16 and len(summary.results) == 16


def test_rerun_failed_redoes_only_failed(tmp_path):
    cfg = config_from_dict({"name": "f", "time_limit": 30,
                            "instances": [{"family": "g", "generator": "generate", "K": [3], "M": [1]}],
                            "methods": [{"method": "pmtp"}, {"method": "ttp"}]})
    out = tmp_path / "o"
    run_bench(cfg, out, workers=1, progress=False)
    store = ResultStore(out)
    df = store.frame()
    row = df[df["method"] == "ttp"].iloc[0].to_dict() | {"status": "failed"}
    store.write(row)
    again = run_bench(cfg, out, workers=1, progress=False)
    assert again.ran == 0
    fixed = run_bench(cfg, out, workers=1, progress=False, rerun_failed=True)
    assert fixed.ran == 1 and set(fixed.results["status"]) == {"ok"}


def _task(method, k, m, time_limit, options=None):
    cfg = config_from_dict({"name": "x", "time_limit": time_limit,
                            "instances": [{"family": "g", "generator": "generate", "K": [k], "M": [m]}],
                            "methods": [{"method": method, "options": options or {}}]})
    return expand(cfg)[0].to_dict()


def test_solver_stop_at_time_limit_is_a_timeout_with_incumbent_and_bound():
    row = run_task(_task("stage-milp", 10, 3, 4.0, {"oa_rounds": 0, "refine": False}))
    assert row["status"] == "timeout", row.get("error")
    assert row["upper_bound"] is not None and row["lower_bound"] is not None
    assert row["lower_bound"] <= row["upper_bound"]


def test_killed_task_is_a_timeout_with_what_it_reported():
    row = run_task(_task("stage-milp", 10, 3, 600.0, {"refine": False}), hard_limit_s=20.0)
    assert row["status"] == "timeout" and row["solver_status"] == "killed"
    # the task reported T_low and PMTP's plan before the MILP started
    assert row["lower_bound"] is not None and row["upper_bound"] is not None
    assert row["lower_bound"] <= row["upper_bound"]
    assert json.loads(row["trace"])


def test_crash_is_a_failed_row():
    task = _task("pmtp", 3, 1, 10.0)
    task["recipe"] = dict(task["recipe"], generator="nosuch")
    row = run_task(task)
    assert row["status"] == "failed" and "nosuch" in row["error"]


def test_cli_bad_config_is_one_clear_error(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(CHEAP.replace("time_limit = 30", "time_limit = -3"))
    assert cli_main(["bench", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "time_limit" in err[0] and "-3" in err[0]


def test_joins_an_existing_cluster(tmp_path):
    from dask.distributed import LocalCluster

    cfg = config_from_dict({"name": "s", "time_limit": 30,
                            "instances": [{"family": "g", "generator": "generate", "K": [3], "M": [1, 2]}],
                            "methods": [{"method": "pmtp"}]})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        s = run_bench(cfg, tmp_path / "o", scheduler=cluster.scheduler_address, progress=False)
        assert len(cluster.workers) == 1  # the run neither closed nor resized the cluster it joined
    assert s.ran == 2 and set(s.results["status"]) == {"ok"}
