"""The runner at its edges: interrupts, leftovers, killed tasks, where results go, bad folders and addresses."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from benchmarks import worker
from benchmarks.config import config_from_dict
from benchmarks.tasks import expand
from seamless.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[2]

SLOW = """
name = "slow"
time_limit = 60
[[instances]]
family = "g"
generator = "generate"
K = [3, 4, 5, 6]
M = [1, 2]
seeds = [0, 1, 2]
[[methods]]
method = "pmtp"
[[methods]]
method = "stage-milp"
options = { refine = false }
"""


def _task(method, k, m, time_limit, options=None):
    cfg = config_from_dict({"name": "x", "time_limit": time_limit,
                            "instances": [{"family": "g", "generator": "generate", "K": [k], "M": [m]}],
                            "methods": [{"method": method, "options": options or {}}]})
    return expand(cfg)[0].to_dict()


def test_ctrl_c_stops_once_keeps_rows_and_prints_one_line(tmp_path):
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "seamless.cli", "bench", str(cfg), "--out", str(out),
                             "--workers", "2", "--no-progress", "--no-report"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT, text=True,
                            start_new_session=True)
    rows = out / "rows"
    deadline = time.time() + 180
    while time.time() < deadline and (not rows.exists() or len(list(rows.glob("*.parquet"))) < 2):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the whole foreground group
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [l for l in err.splitlines() if l.strip()]
    assert lines[-1] == "seamless bench: interrupted", err
    kept = pd.read_parquet(out / "results.parquet")
    assert len(kept) >= 2 and set(kept["status"]) <= {"ok", "timeout"}


def test_task_files_live_in_the_worker_folder_and_stale_folders_go(tmp_path):
    stale = Path(tempfile.gettempdir()) / "seamless-worker-999999999-stale"
    stale.mkdir(exist_ok=True)
    (stale / "left.txt").write_text("from a worker that was killed")
    worker._TMP = None  # as in a fresh worker process
    row = worker.run_task(_task("pmtp", 3, 1, 10.0))
    assert row["status"] == "ok"
    assert not stale.exists()
    mine = Path(worker._tmp())
    assert mine.name.startswith(f"seamless-worker-{os.getpid()}-")
    assert not list(mine.glob("task-*"))  # each task's files went with the task
    assert not list(Path(tempfile.gettempdir()).glob("seamless-task-*"))


def test_a_killed_time_indexed_task_keeps_t_low():
    row = worker.run_task(_task("time-milp", 6, 3, 600.0, {"dt": 1.0}), hard_limit_s=8.0)
    assert row["status"] == "timeout" and row["solver_status"] == "killed"
    assert row["lower_bound"] is not None  # T_low, reported before the grid is built


def test_default_results_folder_is_not_the_committed_one(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "t.toml"
    cfg.write_text('name = "edge"\n[[instances]]\nfamily = "g"\ngenerator = "generate"\nK = [2]\nM = [1]\n'
                   '[[methods]]\nmethod = "bound"\n')
    monkeypatch.chdir(tmp_path)
    assert cli_main(["bench", str(cfg), "--workers", "1", "--no-progress", "--no-report"]) == 0
    err = capsys.readouterr().err
    assert "results go to out/bench/edge" in err and "--out results/bench/edge" in err
    assert (tmp_path / "out" / "bench" / "edge" / "results.csv").exists()
    assert not (tmp_path / "results").exists()


def test_rows_are_sorted_by_instance_label_and_key(tmp_path):
    cfg = config_from_dict({"name": "s", "time_limit": 30,
                            "instances": [{"family": "g", "generator": "generate", "K": [2, 3], "M": [1, 2]}],
                            "methods": [{"method": "bound"}, {"method": "pmtp"}]})
    from benchmarks.runner import run_bench

    df = run_bench(cfg, tmp_path / "o", workers=2, progress=False).results
    keys = list(zip(df["family"], df["instance"], df["label"], df["repetition"], df["key"]))
    assert keys == sorted(keys)
    csv = pd.read_csv(tmp_path / "o" / "results.csv")
    assert list(csv["key"]) == list(df["key"])


def test_bad_folders_and_addresses_are_one_line(tmp_path, capsys):
    assert cli_main(["bench-report", str(tmp_path / "nosuch")]) == 2
    assert "no such results folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert cli_main(["bench-report", str(tmp_path / "empty")]) == 2
    assert "no run.json" in capsys.readouterr().err
    cfg = tmp_path / "t.toml"
    cfg.write_text('name = "edge"\n[[instances]]\nfamily = "g"\ngenerator = "generate"\nK = [2]\nM = [1]\n'
                   '[[methods]]\nmethod = "bound"\n')
    t0 = time.time()
    assert cli_main(["bench", str(cfg), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9",
                     "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("seamless bench: error: --scheduler = 'tcp://127.0.0.1:9': no Dask scheduler")
    assert time.time() - t0 < 25
    (tmp_path / "afile").write_text("x")
    assert cli_main(["bench", str(cfg), "--out", str(tmp_path / "afile"), "--no-progress"]) == 2
    assert "--out" in capsys.readouterr().err
