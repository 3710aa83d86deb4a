"""One interface for every method: planners, bounds, MILPs, the MINLP, refinements.

A method is one class in one file, registered with :func:`register`:

- ``name`` (as the command line and bench configs spell it), ``summary`` (one
  line) and ``command`` (the subcommand that offers it: ``plan``, ``solve`` or
  ``bound``; ``bench`` for a diagnostic only the benchmark runner runs);
- ``options_type``, a frozen dataclass derived from :class:`Options`
  (:mod:`seamless.options`; re-exported here). Each
  option is declared once, as a field made by :func:`option` with its
  default, its help and its constraints (choices, bounds). The dataclass
  checks itself when it is made, so an option object that exists is valid.
  Everything else is generated from it: the command line's flags and help
  (:func:`add_option_flags`, :func:`options_from_args`), the options a bench
  config may give (:meth:`Options.from_mapping`), the settings a bench row
  records (:meth:`Options.to_dict`) and option files
  (:meth:`Options.from_file`);
- ``solve(instance, options, progress) -> Outcome``. :class:`Outcome` is the
  one result type of every method; it checks itself too (a plan it carries
  has passed the verifier, a lower bound never exceeds the upper one).
  :class:`Progress` hears the incumbent and the bound as they improve.

:func:`load_methods` imports every module of :data:`METHOD_PACKAGES`, so a new
file that registers a method is all it takes to add one.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import json
import math
import pkgutil
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from seamless.errors import InputError
from seamless.options import Options, OptionSpec, option

__all__ = [
    "COMMANDS",
    "METHOD_PACKAGES",
    "NARROWER",
    "PROBLEMS",
    "STATUSES",
    "Method",
    "OptionSpec",
    "Options",
    "Outcome",
    "Progress",
    "StderrProgress",
    "add_option_flags",
    "bound_holds_for",
    "flag_names",
    "get_method",
    "load_methods",
    "method_names",
    "method_types",
    "option",
    "options_from_args",
    "plan_counts_for",
    "register",
]

#: The subcommands that offer methods; ``bench``: methods only the benchmark runner offers (scenario-level
#: diagnostics such as ``benchmarks.diagnostics``), never a subcommand of their own.
COMMANDS = ("plan", "solve", "bound", "bench")
#: Packages (every module of each) and modules that may register methods (imported by :func:`load_methods`).
METHOD_PACKAGES = ("heuristics", "formulations", "benchmarks.diagnostics")
#: ``Outcome.status``: finished, stopped at a limit with what it had, or no result.
STATUSES = ("ok", "timeout", "failed")
#: The four problems (docs/model.md section 11), and for each the problems whose plans it allows:
#: every plan of a narrower problem is a plan of a wider one, so a bound of the wider one holds for it.
PROBLEMS = ("p1-joint", "p1-region", "p2-joint", "p2-region")
NARROWER = {"p1-joint": PROBLEMS, "p1-region": ("p1-region", "p2-region"), "p2-joint": ("p2-joint", "p2-region"),
            "p2-region": ("p2-region",)}


def bound_holds_for(bound_problem: str, problem: str) -> bool:
    """Whether a lower bound proven for ``bound_problem`` bounds ``problem``'s optimum (``problem`` is narrower)."""
    return problem in NARROWER[bound_problem]


def plan_counts_for(plan_problem: str, problem: str) -> bool:
    """Whether a verified plan of ``plan_problem`` is a plan of ``problem`` (``problem`` is wider)."""
    return plan_problem in NARROWER[problem]


#: A lower bound may exceed a verified completion time by this much before it is a contradiction:
#: the verifier accepts distances up to 1e-3 m beyond a range (1e-3 m / v_max of seconds) and the
#: solvers meet their rows to their own tolerances.
BOUND_TOL_S = 1e-4
BOUND_TOL_REL = 1e-6


# -- progress --------------------------------------------------------------------------------
class Progress:
    """What a running method has so far: its best incumbent, its best bound and their trace.

    Methods call :meth:`report` (or the object itself) whenever either
    improves or a step ends; subclasses show it (:class:`StderrProgress`) or
    store it (the bench worker's, so that a killed task still has a row).
    """

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.incumbent: float | None = None
        self.bound: float | None = None
        self.note: str | None = None
        self.trace: list[tuple[float, float | None, float | None]] = []

    def report(self, incumbent: float | None = None, bound: float | None = None, note: str | None = None) -> None:
        if incumbent is not None and math.isfinite(incumbent) and (self.incumbent is None or incumbent < self.incumbent):
            self.incumbent = float(incumbent)
        if bound is not None and math.isfinite(bound) and (self.bound is None or bound > self.bound):
            self.bound = float(bound)
        if note is not None:
            self.note = note
        self.trace.append((time.perf_counter() - self.t0, self.incumbent, self.bound))
        self.emit()

    __call__ = report

    def emit(self) -> None:
        """Show or store the latest state (the base class keeps it only)."""

    def to_dict(self) -> dict[str, Any]:
        return {"incumbent": self.incumbent, "bound": self.bound, "trace": self.trace, "note": self.note}


class StderrProgress(Progress):
    """Progress as one line per report on standard error: elapsed, step, incumbent, bound."""

    def __init__(self, label: str, stream=None) -> None:
        super().__init__()
        self.label = label
        self.stream = stream

    def emit(self) -> None:
        fmt = lambda x: "-" if x is None else f"{x:.3f} s"  # noqa: E731
        line = (f"[{time.perf_counter() - self.t0:7.1f} s] {self.label}: {self.note or ''}"
                f" (best plan {fmt(self.incumbent)}, bound {fmt(self.bound)})")
        print(line, file=self.stream or sys.stderr, flush=True)


# -- outcomes --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Outcome:
    """What one method did on one instance: the one result type of every method.

    Attributes
    ----------
    method
        The method's name.
    status
        ``"ok"`` (finished: a verified plan, a bound, a proven optimum),
        ``"timeout"`` (stopped at a limit, with what it had) or ``"failed"``
        (no result; ``error`` says why).
    solver_status
        The method's own word (``"optimal"``, ``"feasible"``, ``"verified"``, ...).
    plan, stage_plan, report
        The best verified timed plan, its stage plan where the method makes
        one, and the verifier's report on the plan.
    completion_time
        The plan's completion time (s).
    lower_bound, upper_bound
        Proven bounds on the optimum of the problem the method addresses (s).
    nodes
        Branch-and-bound nodes, where reported.
    wall_s
        Seconds the method ran.
    error
        Why a failed method failed.
    info
        Method-specific facts, JSON-serialisable.
    notes
        What the method wants a reader to know.
    bound_problem
        The problem (:data:`PROBLEMS`) whose optimum ``lower_bound`` bounds
        (it then bounds every narrower one too: :func:`bound_holds_for`).
    """

    method: str
    status: str
    solver_status: str | None = None
    plan: Any = None
    stage_plan: Any = None
    report: Any = None
    completion_time: float | None = None
    lower_bound: float | None = None
    upper_bound: float | None = None
    nodes: int | None = None
    wall_s: float | None = None
    error: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    bound_problem: str | None = None

    def __post_init__(self) -> None:
        if self.bound_problem is not None and self.bound_problem not in PROBLEMS:
            raise ValueError(f"Outcome.bound_problem = {self.bound_problem!r}: expected one of {', '.join(PROBLEMS)}")
        if self.lower_bound is not None and self.bound_problem is None:
            raise ValueError(f"Outcome of {self.method}: a lower bound says which problem it bounds (bound_problem)")
        if self.status not in STATUSES:
            raise ValueError(f"Outcome.status = {self.status!r}: expected one of {', '.join(STATUSES)}")
        if self.status == "failed" and not self.error:
            raise ValueError("Outcome: a failed outcome says why (error)")
        if self.plan is not None:
            if self.report is None or not self.report.feasible:
                raise ValueError(f"Outcome of {self.method}: a plan is returned only once the verifier accepts it")
            if self.completion_time is None or abs(self.completion_time - self.report.completion_time) > 1e-6:
                raise ValueError(f"Outcome of {self.method}: completion_time {self.completion_time} is not the "
                                 f"verified plan's {self.report.completion_time}")
        lo, up = self.lower_bound, self.upper_bound
        for name, v in (("lower_bound", lo), ("upper_bound", up), ("completion_time", self.completion_time)):
            if v is not None and math.isnan(v):
                raise ValueError(f"Outcome of {self.method}: {name} is NaN")
        if lo is not None and up is not None and lo > up + BOUND_TOL_S + BOUND_TOL_REL * abs(up):
            raise ValueError(f"Outcome of {self.method}: lower bound {lo:.9g} s exceeds the upper bound {up:.9g} s")

    @property
    def gap(self) -> float | None:
        """``(upper - lower) / upper``, at least 0, where both are known."""
        if self.lower_bound is None or self.upper_bound is None or not self.upper_bound > 0:
            return None
        if not math.isfinite(self.lower_bound) or not math.isfinite(self.upper_bound):
            return None
        return max(0.0, (self.upper_bound - self.lower_bound) / self.upper_bound)

    @property
    def plan_problem(self) -> str | None:
        """The narrowest problem the verified plan belongs to: ``p2-*`` with a stage plan, else ``p1-*``."""
        if self.plan is None:
            return None
        return ("p2-" if self.stage_plan is not None else "p1-") + self.plan.assignment

    @property
    def times(self):
        """Completion, collecting and other time of the plan (:func:`seamless.plan.plan_times`)."""
        from seamless.plan import plan_times

        return None if self.plan is None else plan_times(self.plan)

    def to_dict(self) -> dict[str, Any]:
        """The outcome without its plans, JSON-serialisable."""
        return {"method": self.method, "status": self.status, "solver_status": self.solver_status,
                "completion_time": self.completion_time, "lower_bound": self.lower_bound,
                "upper_bound": self.upper_bound, "gap": self.gap, "plan_problem": self.plan_problem,
                "bound_problem": self.bound_problem, "nodes": self.nodes, "wall_s": self.wall_s,
                "error": self.error, "notes": list(self.notes), "info": dict(self.info)}


# -- methods and their registry ---------------------------------------------------------------
class Method:
    """Base of every method (one file each; register the subclass with :func:`register`)."""

    name: ClassVar[str]
    summary: ClassVar[str]
    command: ClassVar[str]
    options_type: ClassVar[type[Options]] = Options
    #: Whether the method's plans come with a stage plan (``--stage-out``).
    makes_stage_plan: ClassVar[bool] = False

    def solve(self, instance, options: Options, progress: Progress) -> Outcome:
        raise NotImplementedError

    def run(self, instance, options: Options | None = None, progress: Progress | None = None, /,
            **overrides: Any) -> Outcome:
        """:meth:`solve` with ``options`` (default: the defaults) and ``overrides``."""
        opts = self.options_type.build(options, **overrides)
        return self.solve(instance, opts, progress if progress is not None else Progress())

    def task_options(self, options: Options, time_limit: float) -> Options:
        """The options of a bench task with limit ``time_limit`` (s).

        By default an option ``time_limit`` gets the task's limit, and an
        option ``threads`` left at ``None`` becomes 1 (tasks run side by side,
        one core each). Methods that share a task's limit among several solves
        override this.
        """
        names = {s.name for s in options.specs()}
        over: dict[str, Any] = {}
        if "time_limit" in names:
            over["time_limit"] = float(time_limit)
        if "threads" in names and getattr(options, "threads") is None:
            over["threads"] = 1
        return dataclasses.replace(options, **over) if over else options


_REGISTRY: dict[str, type[Method]] = {}
_LOADED = False


def register(cls: type[Method]) -> type[Method]:
    """Class decorator: make a method available by its ``name``."""
    for attr in ("name", "summary", "command"):
        if not isinstance(getattr(cls, attr, None), str):
            raise TypeError(f"{cls.__name__} must set the class attribute {attr}")
    if cls.command not in COMMANDS:
        raise TypeError(f"{cls.__name__}.command = {cls.command!r}: expected one of {COMMANDS}")
    if not (isinstance(cls.options_type, type) and issubclass(cls.options_type, Options)):
        raise TypeError(f"{cls.__name__}.options_type must be a subclass of Options")
    cls.options_type.specs()  # every field declared with option(), types supported
    other = _REGISTRY.get(cls.name)
    if other is not None and other.__qualname__ != cls.__qualname__:
        raise TypeError(f"two methods are named {cls.name!r}: {other.__module__} and {cls.__module__}")
    _REGISTRY[cls.name] = cls
    return cls


def load_methods() -> None:
    """Import every entry of :data:`METHOD_PACKAGES`: a package with every module in it (not its
    command-line modules), or a single module."""
    global _LOADED
    if _LOADED:
        return
    for pkg_name in METHOD_PACKAGES:
        try:
            pkg = importlib.import_module(pkg_name)
        except ModuleNotFoundError as exc:
            if exc.name != pkg_name and not pkg_name.startswith(f"{exc.name}."):  # a missing dependency is an error
                raise
            continue
        if not hasattr(pkg, "__path__"):  # a module, not a package
            continue
        for mod in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg_name}."):
            if mod.name.rsplit(".", 1)[-1] not in ("cli", "__main__"):
                importlib.import_module(mod.name)
    _LOADED = True


def method_types(command: str | None = None) -> list[type[Method]]:
    """Every registered method (of one subcommand), by name."""
    load_methods()
    return [c for _, c in sorted(_REGISTRY.items()) if command is None or c.command == command]


def method_names(command: str | None = None) -> tuple[str, ...]:
    return tuple(c.name for c in method_types(command))


def get_method(name: str, command: str | None = None) -> Method:
    """The method ``name`` (of ``command``, if given); an unknown name is an :class:`InputError`."""
    load_methods()
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None or (command is not None and cls.command != command):
        raise InputError("method", name, f"unknown method; known: {', '.join(method_names(command))}")
    return cls()


# -- the command line, generated from the options --------------------------------------------
def _parse_pair(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        return k, json.loads(v)
    except ValueError:
        return k, v


def add_option_flags(parser: argparse.ArgumentParser, methods: Sequence[type[Method]]) -> None:
    """Add one flag per option of ``methods`` (each name once), with help and defaults from the options.

    A flag not given is absent from the parsed namespace, so that the chosen
    method's own default applies (:func:`options_from_args`).
    """
    by_name: dict[str, list[tuple[str, OptionSpec]]] = {}
    for m in methods:
        for spec in m.options_type.specs():
            if spec.cli:
                by_name.setdefault(spec.name, []).append((m.name, spec))
    group = parser.add_argument_group("method options (generated from each method's options)")
    for name, entries in by_name.items():
        spec = entries[0][1]
        owners = [m for m, _ in entries]
        by_help: dict[str, list[str]] = {}
        for m, s in entries:
            by_help.setdefault(s.help, []).append(m)
        text = spec.help if len(by_help) == 1 else "; ".join(f"{', '.join(ms)}: {h}" for h, ms in by_help.items())
        by_default: dict[str, list[str]] = {}
        for m, s in entries:
            by_default.setdefault(s.describe_default(), []).append(m)
        if len(by_default) > 1:
            text += " (default " + "; ".join(f"{', '.join(ms)} {d}" for d, ms in by_default.items()) + ")"
        elif spec.default is not None:  # a default of none is what the help says none means
            text += f" (default {spec.describe_default()})"
        if len(owners) < len(methods):
            text += f" [{', '.join(owners)}]"
        kw: dict[str, Any] = {"dest": f"opt_{name}", "default": argparse.SUPPRESS, "help": text.replace("%", "%%")}
        same_choices = len({s.choices for _, s in entries}) == 1
        if spec.base is bool:
            kw["action"] = argparse.BooleanOptionalAction
        elif spec.base is tuple:
            kw["nargs"] = "+"
            if same_choices and spec.choices:
                kw["choices"] = spec.choices
        elif spec.base is dict:
            kw.update(nargs="+", type=_parse_pair, metavar="NAME=VALUE")
        else:
            kw["type"] = spec.base
            if same_choices and spec.choices:
                kw["choices"] = spec.choices
            else:
                kw["metavar"] = spec.metavar or name.upper()
        group.add_argument(spec.flag, **kw)


@contextlib.contextmanager
def flag_names(method: type[Method] | Method):
    """Inside the block, an :class:`InputError` that names one of ``method``'s options names its flag instead.

    A method checks some values only against the instance (a step too short
    for it, say); on the command line the user should read the flag they typed.
    """
    try:
        yield
    except InputError as exc:
        spec = next((s for s in method.options_type.specs() if s.name == exc.field and s.cli), None)
        if spec is None:
            raise
        raise InputError(spec.flag, exc.value, exc.reason) from None


def options_from_args(method: type[Method] | Method, args: argparse.Namespace) -> Options:
    """The chosen method's options from parsed flags; a flag it does not take is an :class:`InputError`."""
    specs = {s.name: s for s in method.options_type.specs() if s.cli}
    given: dict[str, Any] = {}
    for key, value in vars(args).items():
        if not key.startswith("opt_"):
            continue
        name = key[4:]
        if name not in specs:
            flag = "--" + name.replace("_", "-")
            owners = [m.name for m in method_types(method.command)
                      if any(s.name == name for s in m.options_type.specs())]
            raise InputError(flag, value, f"not an option of {method.name}"
                             + (f" (it is of {', '.join(owners)})" if owners else ""))
        if specs[name].base is dict:
            value = dict(value)
        given[name] = value
    try:
        return method.options_type(**given)
    except InputError as exc:
        spec = specs.get(exc.field)
        raise InputError(spec.flag if spec else exc.field, exc.value, exc.reason) from None
