"""The one small interface every benchmarked method sits behind.

A solver takes a CP instance, its options, a per-task time limit and a
:class:`Progress` to report what it has so far, and returns an
:class:`Outcome`. Every plan it hands back has passed the verifier
(``seamless.verify``); a method that cannot give one says so in ``status``.
"""

from __future__ import annotations

import inspect
import json
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from seamless.errors import InputError
from seamless.instance import Instance

__all__ = ["Outcome", "Progress", "Solver", "options_of"]

STATUSES = ("ok", "timeout", "failed")


@dataclass(frozen=True)
class Outcome:
    """What one task measured.

    Attributes
    ----------
    status
        ``"ok"`` (finished: a heuristic's verified plan, a bound, a proven
        optimum), ``"timeout"`` (stopped at the time limit, with what it had)
        or ``"failed"`` (no result; ``error`` says why).
    solver_status
        The method's own word (``"optimal"``, ``"feasible"``, ``"Solve_Succeeded"``...).
    completion_time
        Completion time of the method's verified plan (s), or ``None``.
    lower_bound, upper_bound, gap
        Certified bounds on the optimum where the method gives them.
    nodes
        Branch-and-bound nodes, where reported.
    extra
        Method-specific facts, JSON-serialisable.
    """

    status: str
    solver_status: str | None = None
    completion_time: float | None = None
    lower_bound: float | None = None
    upper_bound: float | None = None
    gap: float | None = None
    nodes: int | None = None
    error: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} not in {STATUSES}")


class Progress:
    """Where a running task leaves what it has, so that a killed task still has a row.

    Every :meth:`report` appends ``(t, incumbent, bound)`` to the trace and, if
    a path was given, rewrites that JSON file atomically (write, then rename).
    """

    def __init__(self, path: str | None = None) -> None:
        self.path = path
        self.t0 = time.perf_counter()
        self.incumbent: float | None = None
        self.bound: float | None = None
        self.trace: list[tuple[float, float | None, float | None]] = []
        self.note: str | None = None

    def report(self, incumbent: float | None = None, bound: float | None = None, note: str | None = None) -> None:
        if incumbent is not None and (self.incumbent is None or incumbent < self.incumbent):
            self.incumbent = float(incumbent)
        if bound is not None and (self.bound is None or bound > self.bound):
            self.bound = float(bound)
        if note is not None:
            self.note = note
        self.trace.append((time.perf_counter() - self.t0, self.incumbent, self.bound))
        if self.path is not None:
            tmp = f"{self.path}.tmp"
            with open(tmp, "w") as fh:
                json.dump(self.to_dict(), fh)
            os.replace(tmp, self.path)

    def to_dict(self) -> dict[str, Any]:
        return {"incumbent": self.incumbent, "bound": self.bound, "trace": self.trace, "note": self.note}


def options_of(func: Callable, exclude: tuple[str, ...] = ()) -> dict[str, Any]:
    """The keyword-only options of ``func`` and their defaults (minus ``exclude``)."""
    sig = inspect.signature(func)
    return {n: p.default for n, p in sig.parameters.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY and n not in exclude}


@dataclass(frozen=True)
class Solver:
    """A benchmarked method.

    Attributes
    ----------
    name
        As configs spell it.
    defaults
        Every option it accepts, with its default.
    choices
        For options with a fixed set of values, that set.
    run
        ``run(instance, options, time_limit, progress) -> Outcome``.
    description
        One line for ``seamless bench --list`` and reports.
    """

    name: str
    defaults: Mapping[str, Any]
    run: Callable[[Instance, Mapping[str, Any], float, Progress], Outcome]
    description: str
    choices: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    def check_options(self, options: Mapping[str, Any], where: str) -> None:
        """Raise :class:`InputError` for an unknown option or a value of the wrong kind."""
        for key, value in options.items():
            if key not in self.defaults:
                known = ", ".join(sorted(self.defaults)) or "none"
                raise InputError(f"{where}.{key}", value, f"unknown option of {self.name}; known: {known}")
            if key in self.choices:
                if value not in self.choices[key]:
                    raise InputError(f"{where}.{key}", value,
                                     f"expected one of {', '.join(map(str, self.choices[key]))}")
                continue
            default = self.defaults[key]
            if isinstance(default, bool):
                ok = isinstance(value, bool)
            elif default is None:  # numbers (not negative), strings or tables; the method checks the rest
                ok = (isinstance(value, (str, Mapping)) or
                      (isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0))
            elif isinstance(default, (int, float)):
                ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0
            else:
                ok = isinstance(value, type(default))
            if not ok:
                raise InputError(f"{where}.{key}", value,
                                 f"expected a value like the default {default!r}" if default is not None
                                 else "expected a non-negative number")

    def resolved(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """``options`` on top of the defaults."""
        return {**self.defaults, **options}
