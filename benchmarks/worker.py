"""Running one task: in a child process, under a hard time limit, always ending in a row.

:func:`run_task` is what a Dask worker calls. It hands the task, as JSON, to
the worker's child process (``python -m benchmarks.worker --serve``, in a new
process group, started once and reused) and waits. The child builds the
instance, runs the method with the task's time limit and writes its row. A child still running at the hard limit,
``HARD_FACTOR * time_limit + HARD_GRACE_S`` seconds, is killed together with
everything it started (Bonmin's process, for one); its row is then a
``timeout`` with the incumbent and bound it last reported (see
:class:`FileProgress`). A child that crashes gives a
``failed`` row with the end of its stderr. Nothing raises: every task gives
exactly one row.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from seamless.method import Progress

__all__ = ["HARD_FACTOR", "HARD_GRACE_S", "run_task", "execute", "hard_limit"]

#: A task is killed at HARD_FACTOR * time_limit + HARD_GRACE_S seconds: the methods share the
#: time limit among their solves themselves; the slack covers building models, refining and verifying.
HARD_FACTOR = 1.5
HARD_GRACE_S = 30.0


def hard_limit(time_limit: float) -> float:
    return HARD_FACTOR * float(time_limit) + HARD_GRACE_S


@lru_cache(maxsize=1)
def _environment() -> dict[str, str]:
    from benchmarks.environment import environment

    env = environment()
    env.pop("timestamp_utc", None)
    return {f"env_{k}": v for k, v in env.items()} | {"env_host": socket.gethostname(), "env_commit": _commit()}


def _commit() -> str:
    """The git commit of the code that ran (``+dirty`` with uncommitted changes outside ``results/``), or
    ``unknown``."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=here, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        # results/ holds outputs, not code: a run that rewrites a committed results folder (its run.json first)
        # does not make the code that ran dirty
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ":/",
                                ":(top,exclude)results"], cwd=here, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head + ("+dirty" if dirty else "")) if head else "unknown"


def _base_row(task: Mapping[str, Any]) -> dict[str, Any]:
    recipe = task["recipe"]
    return {
        "key": task["key"], "config": task["config"], "family": task["family"], "instance": recipe.get("name"),
        "instance_seed": recipe.get("seed"), "recipe": json.dumps(recipe, sort_keys=True),
        "method": task["method"], "label": task["label"], "options": json.dumps(task["options"], sort_keys=True),
        "time_limit_s": float(task["time_limit"]), "repetition": int(task["repetition"]),
        "sweep_param": task.get("sweep_param"),
        "sweep_value": None if task.get("sweep_value") is None else float(task["sweep_value"]),
    }


class FileProgress(Progress):
    """Progress kept in a JSON file, rewritten atomically at every report, so that a killed task has a row."""

    def __init__(self, path: str | None = None) -> None:
        super().__init__()
        self.path = path

    def emit(self) -> None:
        if self.path is not None:
            tmp = f"{self.path}.tmp"
            with open(tmp, "w") as fh:
                json.dump(self.to_dict(), fh)
            os.replace(tmp, self.path)


def _plan_facts(out) -> dict[str, Any]:
    """What a row records of a method's verified plan: how its time splits, its margins, its stages."""
    if out.plan is None:
        return {}
    times = out.times
    return {"hover_time": times.hover_time, "flight_time": times.flight_time,
            "margins": json.dumps(dict(out.report.margins.__dict__)),
            "num_stages": None if out.stage_plan is None else len(out.stage_plan.stages)}


def _instance_facts(inst) -> dict[str, Any]:
    """What a row records of its instance: its ``source`` without the scenario's parameters (the recipe has
    them), the radii and speed, the total hover and the distance of the farthest CP from the BS."""
    import numpy as np

    facts = {k: v for k, v in (inst.source or {}).items() if k != "params"}
    far = float(np.max(np.linalg.norm(inst.cp_xy - np.asarray(inst.bs), axis=1))) if inst.num_cps else 0.0
    facts.update(r_u2u=inst.r_u2u, r_u2b=inst.r_u2b, v_max=inst.v_max,
                 hover_total=float(sum(cp.hover for cp in inst.cps)), farthest_cp=far)
    return facts


def execute(task: Mapping[str, Any], progress_path: str | None = None) -> dict[str, Any]:
    """Run one task in this process and return its row (never raises for a method's failure).

    The row records the method's outcome and ``settings``, every option the
    method ran with (its options dataclass, after the task's time limit was
    applied), so that a row says exactly what ran.
    """
    from benchmarks.tasks import make_instance
    from seamless.method import get_method

    row = _base_row(task)
    progress = FileProgress(progress_path)
    t0 = time.perf_counter()
    try:  # wall_s counts the method's run only: not imports, not building the instance
        recipe = dict(task["recipe"])
        name = recipe.pop("name", None)
        inst = make_instance(recipe, name)
        row.update(K=inst.num_cps, M=inst.num_uavs, instance_facts=json.dumps(_instance_facts(inst), sort_keys=True,
                                                                             default=str))
        method = get_method(task["method"])
        options = method.options_type.from_mapping(task["options"], "options", bench=True)
        options = method.task_options(options, float(task["time_limit"]))
        row["settings"] = json.dumps(options.to_dict(), sort_keys=True, default=str)
        t0 = progress.t0 = time.perf_counter()
        out = method.solve(inst, options, progress)
        row.update(status=out.status, solver_status=out.solver_status, completion_time=out.completion_time,
                   lower_bound=out.lower_bound, upper_bound=out.upper_bound, gap=out.gap, nodes=out.nodes,
                   error=out.error, extra=json.dumps(dict(out.info), default=str), plan_problem=out.plan_problem,
                   bound_problem=out.bound_problem, **_plan_facts(out))
    except Exception as exc:  # noqa: BLE001 - a method's crash is a failed row, with its traceback
        row.update(status="failed", solver_status="exception", error=f"{type(exc).__name__}: {exc}",
                   extra=json.dumps({"traceback": traceback.format_exc(limit=8)}))
    row["wall_s"] = time.perf_counter() - t0
    row["trace"] = json.dumps(progress.trace)
    return row


def _finish(row: dict[str, Any], wall: float) -> dict[str, Any]:
    row.setdefault("wall_s", wall)
    row["task_wall_s"] = wall
    row["finished_utc"] = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    row["load_1m"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None  # the machine is shared: say so
    row.update(_environment())
    return row


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _die_with_parent() -> None:
    """In the child, before exec: on Linux, be killed when the worker that started it dies."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class _Child:
    """A long-lived ``python -m benchmarks.worker --serve`` process that runs tasks one at a time.

    Imports are paid once per Dask worker, not once per task. The child reads
    one line per task on stdin (the task, row and progress files) and answers
    on a pipe of its own (solvers write to stdout from C, so stdout is not
    used). A child that overruns is killed with its process group; the next
    task starts a fresh one.
    """

    def __init__(self, tmp: str) -> None:
        read_fd, write_fd = os.pipe()
        self.stderr_path = os.path.join(tmp, f"child-{os.getpid()}-{time.monotonic_ns()}.stderr")
        self._err = open(self.stderr_path, "w")
        env = dict(os.environ, TMPDIR=tmp)  # whatever a task leaves in its temp files goes with this folder
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "benchmarks.worker", "--serve", str(write_fd)], stdin=subprocess.PIPE, env=env,
            stdout=subprocess.DEVNULL, stderr=self._err, pass_fds=(write_fd,), start_new_session=True, text=True,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
        os.close(write_fd)
        self.answers = os.fdopen(read_fd, "r")

    def run(self, paths: tuple[str, str, str], timeout: float) -> str:
        """``"done"``, ``"timeout"`` (killed) or ``"died"``."""
        import select

        try:
            self.proc.stdin.write("\t".join(paths) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            return "died"
        ready, _, _ = select.select([self.answers], [], [], timeout)
        if not ready:
            self.kill()
            return "timeout"
        return "done" if self.answers.readline() else "died"

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_tail(self) -> str:
        self._err.flush()
        return Path(self.stderr_path).read_text()[-2000:] if os.path.exists(self.stderr_path) else ""

    def kill(self) -> None:
        _kill_group(self.proc)


_CHILD: _Child | None = None
_TMP: str | None = None
_PREFIX = "seamless-worker-"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _tmp() -> str:
    """This worker's temporary folder (made on first use, removed at exit); stale ones of dead workers go."""
    global _TMP
    if _TMP is None:
        import atexit
        import shutil

        root = Path(tempfile.gettempdir())
        for old in root.glob(f"{_PREFIX}*"):
            pid = old.name[len(_PREFIX):].split("-")[0]
            if pid.isdigit() and not _pid_alive(int(pid)):
                shutil.rmtree(old, ignore_errors=True)
        _TMP = tempfile.mkdtemp(prefix=f"{_PREFIX}{os.getpid()}-")
        atexit.register(shutil.rmtree, _TMP, True)
    return _TMP


def _child() -> _Child:
    global _CHILD
    if _CHILD is None or not _CHILD.alive():
        _CHILD = _Child(_tmp())
    return _CHILD


def run_task(task: Mapping[str, Any], hard_limit_s: float | None = None) -> dict[str, Any]:
    """Run ``task`` in this worker's child process under a hard time limit; return its row."""
    global _CHILD
    limit = hard_limit(task["time_limit"]) if hard_limit_s is None else hard_limit_s
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"task-{task['key']}-", dir=_tmp()) as tmp:
        tp, op, pp = (os.path.join(tmp, n) for n in ("task.json", "row.json", "progress.json"))
        Path(tp).write_text(json.dumps(dict(task), default=str))
        child = _child()
        outcome = child.run((tp, op, pp), limit)
        wall = time.perf_counter() - t0
        if outcome == "done" and os.path.exists(op):
            return _finish(json.loads(Path(op).read_text()), wall)
        row = _base_row(task)
        if outcome == "timeout":
            _CHILD = None
            got = json.loads(Path(pp).read_text()) if os.path.exists(pp) else {}
            inc, bound = got.get("incumbent"), got.get("bound")
            row.update(status="timeout", solver_status="killed", completion_time=inc, upper_bound=inc,
                       lower_bound=bound, gap=(inc - bound) / inc if inc and bound is not None else None,
                       error=f"killed at the hard limit of {limit:.0f} s", wall_s=wall,
                       trace=json.dumps(got.get("trace", [])), extra=json.dumps({"last_note": got.get("note")}))
            return _finish(row, wall)
        code = child.proc.wait()
        tail = child.stderr_tail().strip()
        _CHILD = None
        row.update(status="failed", solver_status=f"exit {code}",
                   error=f"the task's process ended with code {code}: {tail[-500:]}", wall_s=wall)
        return _finish(row, wall)


def serve(answer_fd: int) -> int:
    """The child's loop: run each task named on stdin, answer on ``answer_fd``."""
    for line in sys.stdin:
        parts = line.rstrip("\n").split("\t")
        if len(parts) != 3:
            continue
        main(parts)
        os.write(answer_fd, b"done\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = argv if argv is not None else sys.argv[1:]
    if argv and argv[0] == "--serve":
        return serve(int(argv[1]))
    task_path, row_path, progress_path = argv
    task = json.loads(Path(task_path).read_text())
    row = execute(task, progress_path)
    tmp = f"{row_path}.tmp"
    Path(tmp).write_text(json.dumps(row, default=str))
    os.replace(tmp, row_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
