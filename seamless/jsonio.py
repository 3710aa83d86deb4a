"""Small helpers shared by the JSON readers of scenarios, instances and plans."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from seamless.errors import InputError

__all__ = ["read_json", "write_json", "number", "point", "integer", "mapping"]


def read_json(path: str | Path, error: type[InputError] = InputError) -> Any:
    """Parse a JSON file; a missing or malformed file raises ``error``."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise error("file", str(p), f"cannot read: {exc.strerror or exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(
            "file", str(p), f"malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None


def write_json(obj: Any, path: str | Path) -> None:
    """Write ``obj`` as indented JSON, creating parent folders."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(obj, indent=2) + "\n")


def number(value: Any, field: str, error: type[InputError] = InputError) -> float:
    """A finite real number (bools are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(field, value, "expected a number")
    x = float(value)
    if not math.isfinite(x):
        raise error(field, value, "expected a finite number")
    return x


def integer(value: Any, field: str, error: type[InputError] = InputError) -> int:
    """An integer (a float with an integral value is accepted)."""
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
