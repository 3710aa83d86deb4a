"""One rule for HiGHS's threads, shared by every module that runs HiGHS; a quiet start (no banner on stdout)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["highs_threads", "quiet_highs", "quiet_fd"]

_STARTED_WITH: list[int | None] = []  # the thread count HiGHS's global scheduler was started with


def highs_threads(threads: int | None) -> int | None:
    """Get HiGHS ready to run with ``threads`` threads (``None``: its default); returns ``threads``.

    HiGHS starts one global thread scheduler per process at its first solve
    and refuses a later solve that asks for another thread count (that solve
    ends with status "unknown"). So when the count changes, the scheduler is
    reset (``Highs.resetGlobalScheduler``, blocking; no solve runs meanwhile in
    this code, which solves one model at a time).
    """
    if _STARTED_WITH and _STARTED_WITH[0] != threads:
        import highspy

        highspy.Highs.resetGlobalScheduler(True)
        _STARTED_WITH.clear()
    if not _STARTED_WITH:
        _STARTED_WITH.append(threads)
    return threads


@contextlib.contextmanager
def quiet_fd(fd: int = 1) -> Iterator[None]:
    """Silence a C library's prints to file descriptor ``fd`` (HiGHS's banner, CBC's reader)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor (an embedded interpreter): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


_BANNER_DONE = False


def quiet_highs():
    """A new ``highspy.Highs`` with output off; the banner HiGHS prints once per process is kept off stdout."""
    import highspy

    global _BANNER_DONE
    if _BANNER_DONE:
        h = highspy.Highs()
    else:
        with quiet_fd(1):
            h = highspy.Highs()
        _BANNER_DONE = True
    h.setOptionValue("output_flag", False)
    return h
