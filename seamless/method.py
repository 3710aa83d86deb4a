"""One interface for every method: planners, bounds, MILPs, the MINLP, refinements.

A method is one class in one file, registered with :func:`register`:

- ``name`` (as the command line and bench configs spell it), ``summary`` (one
  line) and ``command`` (the subcommand that offers it: ``plan``, ``solve`` or
  ``bound``; ``bench`` for a diagnostic only the benchmark runner runs);
- ``options_type``, a frozen dataclass derived from :class:`Options`. Each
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
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from seamless.errors import InputError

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


# -- options ---------------------------------------------------------------------------------
def option(default: Any, help: str, *, choices: Sequence[Any] | None = None, low: float | None = None,
           high: float | None = None, above: float | None = None, below: float | None = None,
           cli: bool = True, bench: bool = True, flag: str | None = None, metavar: str | None = None) -> Any:
    """Declare one option: a dataclass field with its help and constraints.

    ``low``/``high`` are inclusive bounds, ``above``/``below`` exclusive ones.
    ``cli=False`` keeps it off the command line, ``bench=False`` out of bench
    configs (a task's time limit, a file of the user's). ``flag`` overrides
    the command-line name (default ``--name-with-dashes``).
    """
    meta = {"help": help, "choices": tuple(choices) if choices is not None else None, "low": low, "high": high,
            "above": above, "below": below, "cli": cli, "bench": bench, "flag": flag, "metavar": metavar}
    return field(default=default, metadata={"seamless": meta})


@dataclass(frozen=True)
class OptionSpec:
    """What :func:`option` declared for one field, with its resolved type.

    ``base`` is ``bool``, ``int``, ``float``, ``str``, ``tuple`` (of ``str``)
    or ``dict`` (a table of solver options); ``optional`` says whether
    ``None`` is allowed.
    """

    name: str
    base: type
    optional: bool
    default: Any
    help: str
    choices: tuple[Any, ...] | None
    low: float | None
    high: float | None
    above: float | None
    below: float | None
    cli: bool
    bench: bool
    flag: str
    metavar: str | None = None

    def describe_default(self) -> str:
        d = self.default
        if d is None:
            return "none"
        if isinstance(d, bool):
            return "on" if d else "off"
        if isinstance(d, tuple):
            return " ".join(map(str, d)) if d else "none"
        return f"{d:g}" if isinstance(d, float) else str(d)

    def constraint(self) -> str:
        """The rule a value breaks, phrased to complete ``field = value: ...``."""
        parts = []
        if self.above is not None:
            parts.append(f"> {self.above:g}")
        if self.low is not None:
            parts.append(f">= {self.low:g}")
        if self.below is not None:
            parts.append(f"< {self.below:g}")
        if self.high is not None:
            parts.append(f"<= {self.high:g}")
        return " and ".join(parts)


def _resolve(tp: Any) -> tuple[type, bool]:
    """(base type, optional) of an annotation such as ``float | None`` or ``tuple[str, ...]``."""
    optional = False
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        optional = len(args) < len(typing.get_args(tp))
        if len(args) != 1:
            raise TypeError(f"an option's type must be one type or that type | None, not {tp}")
        tp = args[0]
        origin = typing.get_origin(tp)
    if origin is tuple or tp is tuple:
        return tuple, optional
    if origin in (dict, Mapping) or tp in (dict, Mapping) or origin is typing.get_origin(Mapping[str, Any]):
        return dict, optional
    if tp in (bool, int, float, str):
        return tp, optional
    raise TypeError(f"unsupported option type {tp}")


_SPECS: dict[type, tuple[OptionSpec, ...]] = {}


def _specs(cls: type) -> tuple[OptionSpec, ...]:
    if cls not in _SPECS:
        hints = typing.get_type_hints(cls)
        out = []
        for f in dataclasses.fields(cls):
            meta = f.metadata.get("seamless")
            if meta is None:
                raise TypeError(f"{cls.__name__}.{f.name}: declare every option with seamless.method.option()")
            base, optional = _resolve(hints[f.name])
            out.append(OptionSpec(f.name, base, optional, f.default, meta["help"], meta["choices"], meta["low"],
                                  meta["high"], meta["above"], meta["below"], meta["cli"], meta["bench"],
                                  meta["flag"] or "--" + f.name.replace("_", "-"), meta["metavar"]))
        _SPECS[cls] = tuple(out)
    return _SPECS[cls]


def _number(spec: OptionSpec, value: Any) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(spec.name, value, "expected an integer" if spec.base is int else "expected a number")
    if spec.base is int:
        if isinstance(value, float):
            if not math.isfinite(value) or value != int(value):
                raise InputError(spec.name, value, "expected an integer")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise InputError(spec.name, value, "expected a finite number")
    bad = ((spec.low is not None and value < spec.low) or (spec.high is not None and value > spec.high)
           or (spec.above is not None and value <= spec.above) or (spec.below is not None and value >= spec.below))
    if bad:
        raise InputError(spec.name, value, f"must be {spec.constraint()}")
    return value


def _check_value(spec: OptionSpec, value: Any) -> Any:
    """The value, normalised (ints to floats for float options, lists to tuples), or InputError."""
    if value is None:
        if spec.optional:
            return None
        raise InputError(spec.name, value, "a value is required")
    if spec.base is bool:
        if not isinstance(value, bool):
            raise InputError(spec.name, value, "expected true or false")
    elif spec.base in (int, float):
        value = _number(spec, value)
    elif spec.base is str:
        if not isinstance(value, str):
            raise InputError(spec.name, value, "expected a string")
    elif spec.base is tuple:
        if isinstance(value, str) or not isinstance(value, (list, tuple)):
            raise InputError(spec.name, value, "expected a list")
        value = tuple(value)
        for v in value:
            if spec.choices is not None and v not in spec.choices:
                raise InputError(spec.name, list(value), f"each must be one of {', '.join(map(str, spec.choices))}")
        return value
    elif spec.base is dict:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise InputError(spec.name, value, "expected a table of named values")
        return types.MappingProxyType(dict(value))
    if spec.choices is not None and value not in spec.choices:
        raise InputError(spec.name, value, f"expected one of {', '.join(map(str, spec.choices))}")
    return value


@dataclass(frozen=True)
class Options:
    """Base of every method's options (a frozen dataclass of :func:`option` fields).

    Every field is checked when the object is made (type, choices, bounds);
    :meth:`check` adds rules between fields. A bad value raises
    :class:`~seamless.errors.InputError` naming the option.
    """

    def __post_init__(self) -> None:
        for spec in _specs(type(self)):
            object.__setattr__(self, spec.name, _check_value(spec, getattr(self, spec.name)))
        self.check()

    def check(self) -> None:
        """Rules between fields (override; raise :class:`InputError`)."""

    @classmethod
    def specs(cls) -> tuple[OptionSpec, ...]:
        return _specs(cls)

    @classmethod
    def build(cls, options: Options | None = None, /, **overrides: Any) -> Options:
        """``options`` with ``overrides`` (or the defaults with them); unknown names are an error."""
        names = {s.name for s in cls.specs()}
        for key, value in overrides.items():
            if key not in names:
                raise InputError(key, value, f"unknown option; known: {', '.join(sorted(names)) or 'none'}")
        if options is None:
            return cls(**overrides)
        if not isinstance(options, cls):
            raise InputError("options", type(options).__name__, f"expected {cls.__name__}")
        return dataclasses.replace(options, **overrides) if overrides else options

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "options", *, bench: bool = False) -> Options:
        """Options from a table (a bench config's ``options``, a file), errors naming ``where.key``.

        With ``bench``, options declared ``bench=False`` are unknown.
        """
        if not isinstance(data, Mapping):
            raise InputError(where, data, "expected a table of options")
        allowed = {s.name for s in cls.specs() if s.bench or not bench}
        for key, value in data.items():
            if key not in allowed:
                raise InputError(f"{where}.{key}", value,
                                 f"unknown option; known: {', '.join(sorted(allowed)) or 'none'}")
        try:
            return cls(**dict(data))
        except InputError as exc:
            raise InputError(f"{where}.{exc.field}", exc.value, exc.reason) from None

    @classmethod
    def from_file(cls, path: str | Path) -> Options:
        """Options from a TOML or JSON file holding one table of them."""
        from seamless.errors import UnreadableInput

        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise UnreadableInput("options file", str(p), f"cannot read: {exc}") from None
        try:
            data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
        except (ValueError, RecursionError) as exc:
            raise UnreadableInput("options file", str(p), f"not valid {'JSON' if p.suffix == '.json' else 'TOML'}: "
                                  f"{str(exc)[:200]}") from None
        return cls.from_mapping(data, p.name)

    def to_dict(self) -> dict[str, Any]:
        """Every option's value, JSON-serialisable (what a bench row records)."""
        out = {}
        for spec in self.specs():
            v = getattr(self, spec.name)
            out[spec.name] = list(v) if isinstance(v, tuple) else dict(v) if isinstance(v, Mapping) else v
        return out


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
