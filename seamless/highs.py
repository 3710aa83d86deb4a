"""One rule for HiGHS's threads, shared by every module that runs HiGHS."""

from __future__ import annotations

__all__ = ["highs_threads"]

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
