"""One rule for HiGHS's threads, shared by every module that runs HiGHS."""

from __future__ import annotations

__all__ = ["highs_threads", "quiet_highs"]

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


_BANNER_DONE = False


def quiet_highs():
    """A new ``highspy.Highs`` with output off; the banner HiGHS prints once per process is kept off stdout."""
    import os
    import sys

    import highspy

    global _BANNER_DONE
    if _BANNER_DONE:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        try:
            saved = os.dup(1)
        except OSError:
            saved = None
        try:
            if saved is not None:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.close(devnull)
            h = highspy.Highs()
        finally:
            if saved is not None:
                os.dup2(saved, 1)
                os.close(saved)
        _BANNER_DONE = True
    h.setOptionValue("output_flag", False)
    return h
