"""Small helpers shared by the readers and writers of scenarios, instances and plans.

Reading refuses, in one :class:`~seamless.errors.InputError` naming the file,
what Python's own readers would turn into a traceback: bytes that are not
UTF-8, integers beyond the float range (Python refuses to convert those of
more than 4300 digits at all), and nesting deeper than
:data:`~seamless.limits.MAX_DEPTH` (the parser recurses).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from seamless.errors import InputError
from seamless.limits import MAX_DEPTH, MAX_INT_DIGITS
from seamless.outputs import write_output

__all__ = [
    "read_text", "read_json", "check_tree", "kind_of", "json_text", "write_json",
    "number", "point", "integer", "mapping", "seed", "at_most",
]


def read_text(path: str | Path, error: type[InputError] = InputError) -> str:
    """The text of a UTF-8 file (a leading byte-order mark is dropped)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise error("file", str(p), f"cannot read: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(
            "file", str(p), f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start} (line {line})"
        ) from None


class _HugeInt(Exception):
    def __init__(self, digits: str) -> None:
        self.digits = digits


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _HugeInt(text)
    return int(text)


def _huge(num_digits: int) -> str:
    return (f"an integer of {num_digits} digits; no field takes a number beyond the float range "
            f"(about 1.8e308, {MAX_INT_DIGITS} digits)")


def check_tree(data: Any, path: str | Path, error: type[InputError] = InputError) -> Any:
    """Refuse nesting deeper than ``MAX_DEPTH`` and integers beyond the float range.

    For data parsed from any format (JSON, TOML, YAML); returns ``data``.
    """
    stack = [(data, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Mapping):
            children = node.values()
        elif isinstance(node, (list, tuple)):
            children = node
        else:
            if isinstance(node, int) and not isinstance(node, bool) and node.bit_length() > 1024:
                raise error("file", str(path), _huge(int(node.bit_length() * math.log10(2)) + 1))
            continue
        if depth > MAX_DEPTH:
            raise error("file", str(path), f"nested more than {MAX_DEPTH} levels deep; these files need a few")
        stack.extend((c, depth + 1) for c in children)
    return data


def read_json(path: str | Path, error: type[InputError] = InputError) -> Any:
    """Parse a JSON file; a missing, unreadable or malformed file raises ``error``."""
    p = Path(path)
    text = read_text(p, error)
    try:
        data = json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise error(
            "file", str(p), f"malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except _HugeInt as exc:
        raise error("file", str(p), _huge(len(exc.digits.lstrip("-")))) from None
    except RecursionError:
        raise error("file", str(p), f"nested too deeply to read; these files need a few levels, "
                                    f"at most {MAX_DEPTH}") from None
    return check_tree(data, p, error)


#: What each kind of file of the project has and the others lack.
_KINDS = (("cps", "a CP instance"), ("stages", "a stage plan"), ("uavs", "a plan"), ("sns", "a scenario file"))


def kind_of(data: Any) -> str | None:
    """Which of the project's files ``data`` looks like, by its telltale field, or ``None``."""
    if isinstance(data, Mapping):
        for key, kind in _KINDS:
            if key in data:
                return kind
    return None


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON text with a final newline (the form every writer uses)."""
    return json.dumps(obj, indent=2) + "\n"


def write_json(obj: Any, path: str | Path, flag: str | None = None) -> None:
    """Write ``obj`` as indented JSON, atomically, creating parent folders.

    A file that cannot be written raises :class:`~seamless.errors.OutputError`
    naming ``flag`` and leaves nothing behind.
    """
    write_output(path, json_text(obj), flag)


def number(value: Any, field: str, error: type[InputError] = InputError) -> float:
    """A finite real number (bools are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(field, value, "expected a number")
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        x = math.inf
    if not math.isfinite(x):
        raise error(field, value, "expected a finite number")
    return x


def integer(value: Any, field: str, error: type[InputError] = InputError) -> int:
    """An integer (a float with an integral value is accepted)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    x = number(value, field, error)
    if x != int(x):
        raise error(field, value, "expected an integer")
    return int(x)


def point(value: Any, field: str, error: type[InputError] = InputError) -> tuple[float, float]:
    """A 2-D point ``[x, y]``."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise error(field, value, "expected a point [x, y]")
    return (number(value[0], f"{field}[0]", error), number(value[1], f"{field}[1]", error))


def mapping(value: Any, field: str, error: type[InputError] = InputError) -> Mapping[str, Any]:
    """A JSON object."""
    if not isinstance(value, Mapping):
        raise error(field, value, "expected a JSON object")
    return value


def seed(value: Any, field: str = "seed", error: type[InputError] = InputError) -> int:
    """A seed of ``numpy.random.default_rng``: a non-negative integer (numpy integers accepted)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise error(field, value, "expected a non-negative integer")
    return int(value)


def at_most(x: float, limit: float, field: str, unit: str, error: type[InputError] = InputError) -> float:
    """``x`` itself when ``|x| <= limit``; else an error naming the limit (:mod:`seamless.limits`)."""
    if not abs(x) <= limit:
        raise error(field, x, f"beyond the supported {limit:g} {unit}".rstrip())
    return x
