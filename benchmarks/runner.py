"""``seamless bench``: run a config's tasks on Dask and keep every finished row.

By default a ``LocalCluster`` of ``workers`` single-threaded worker processes
runs the tasks; ``scheduler="tcp://host:8786"`` joins an existing cluster
instead (its workers need this package installed), with nothing else
changed. Tasks already in the results folder are skipped (``rerun_failed``
redoes the failed ones), so a killed run picks up where it stopped. Rows are
written by this process as tasks finish (:class:`benchmarks.store.ResultStore`).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd

from benchmarks.config import BenchConfig
from benchmarks.store import ResultStore
from benchmarks.tasks import Task, expand
from benchmarks.worker import hard_limit, run_task

__all__ = ["RunSummary", "plan_run", "run_bench"]


@dataclass(frozen=True)
class RunSummary:
    """How one invocation went."""

    total: int
    skipped: int
    ran: int
    failed: int
    timeouts: int
    results: pd.DataFrame


def plan_run(config: BenchConfig, store: ResultStore, rerun_failed: bool = False) -> tuple[list[Task], list[Task]]:
    """All tasks of the config, and those this invocation has to run."""
    tasks = expand(config)
    done = store.statuses()
    todo = [t for t in tasks if t.key not in done or (rerun_failed and done[t.key] == "failed")]
    return tasks, todo


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, unit="task", file=sys.stderr, dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}] {postfix}")


def run_bench(config: BenchConfig, out: str | Path, *, workers: int = 2, scheduler: str | None = None,
              rerun_failed: bool = False, progress: bool = True,
              on_row: Callable[[dict], None] | None = None, on_start: Callable[[], None] | None = None) -> RunSummary:
    """Run every unfinished task of ``config`` and export the results.

    Parameters
    ----------
    config
        A checked config (:func:`benchmarks.config.load_config`).
    out
        The results folder (rows, ``results.parquet``, ``results.csv``).
    workers
        Worker processes of the local cluster (ignored with ``scheduler``).
    scheduler
        Address of a running Dask scheduler to use instead.
    rerun_failed
        Redo tasks whose stored row is ``failed``.
    progress
        Show a progress bar (done, failed, timeouts, remaining, ETA) on stderr.
    on_row
        Called with every new row (tests use it to stop a run halfway).
    on_start
        Called once the cluster is up and the tasks are known (the command line says where results go).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    from seamless.errors import InputError

    store = ResultStore(out)
    tasks, todo = plan_run(config, store, rerun_failed)
    failed = timeouts = 0
    if todo:
        if scheduler is not None:
            try:
                client, cluster = Client(scheduler, timeout="5s"), None
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError("--scheduler", scheduler, f"no Dask scheduler answers there ({exc})") from None
        else:
            if workers < 1:
                raise InputError("workers", workers, "at least one worker is needed")
            # the workers ignore Ctrl-C (they inherit it): only this process hears it, and stops the run once
            old = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=40)
            finally:
                signal.signal(signal.SIGINT, old)
            client = Client(cluster)
        if on_start is not None:
            on_start()
        bar = _bar(len(todo), progress)
        bar.set_postfix_str(f"failed 0, timeout 0, skipped {len(tasks) - len(todo)} finished")
        heard: list[bool] = []  # Ctrl-C reached this process (the workers may die of it before we notice)

        def _on_sigint(signum, frame):
            heard.append(True)
            raise KeyboardInterrupt

        main_thread = threading.current_thread() is threading.main_thread()  # only there may handlers be set
        old_sigint = signal.signal(signal.SIGINT, _on_sigint) if main_thread else None
        try:
            # longest limits first, so that the slow tasks do not all end up last
            order = sorted(todo, key=lambda t: -t.time_limit)
            futures = [client.submit(run_task, t.to_dict(), hard_limit(t.time_limit), key=f"task-{t.key}",
                                     pure=False) for t in order]
            for fut in as_completed(futures):
                row = fut.result()
                store.write(row)
                failed += row["status"] == "failed"
                timeouts += row["status"] == "timeout"
                bar.update(1)
                bar.set_postfix_str(f"failed {failed}, timeout {timeouts}")
                if on_row is not None:
                    on_row(row)
        except KeyboardInterrupt:
            store.export(t.key for t in tasks)  # what finished is kept, and a rerun resumes from it
            raise
        except Exception:
            time.sleep(0.2)  # a Ctrl-C to the whole group may kill a worker first: its lost connection is not the news
            if heard:
                store.export(t.key for t in tasks)
                raise KeyboardInterrupt from None
            raise
        finally:
            if old_sigint is not None:
                signal.signal(signal.SIGINT, old_sigint)
            bar.close()
            client.close()
            if cluster is not None:
                cluster.close()
    elif on_start is not None:
        on_start()
    df = store.export(t.key for t in tasks)
    return RunSummary(len(tasks), len(tasks) - len(todo), len(todo), failed, timeouts, df)
