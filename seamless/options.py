"""Options of the methods: one frozen dataclass per method, every field declared once with :func:`option`.

:class:`Options` checks every field when an object is made (type, choices,
bounds) and :meth:`Options.check` adds rules between fields, so an options
object that exists is valid. From the fields come the command line's flags
(``seamless.method.add_option_flags``), the options a bench config may give
(:meth:`Options.from_mapping`), option files (:meth:`Options.from_file`) and the
settings a bench row records (:meth:`Options.to_dict`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seamless.errors import InputError

__all__ = ["Options", "OptionSpec", "option"]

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
