"""Errors raised for bad input.

Every error names the field and the offending value, so that a user can
fix a file or a flag without reading the source.
"""

from __future__ import annotations

from typing import Any

__all__ = ["InputError", "UnreadableInput", "OutputError"]


class InputError(ValueError):
    """Invalid value in a scenario, an instance, a plan or an option.

    Parameters
    ----------
    field
        Name of the offending field, dotted for nested fields
        (``"cps[3].hover"``).
    value
        The value that was given.
    reason
        What is wrong with it, phrased so that it completes
        ``"<field> = <value>: <reason>"``.
    """

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {_short(value)}: {reason}")


class UnreadableInput(InputError):
    """A file that is not of the expected form (docs/model.md section 5).

    A plan that names a CP or UAV the instance does not have, or that is not
    a plan at all, is unreadable; the verifier exits with status 2 on it
    rather than judging it infeasible.
    """


class OutputError(InputError):
    """An output file that cannot be written (a missing permission, a parent that
    is a file, a full disk, a target that is a directory or a device).

    ``field`` is the option that named the file (``"--out"``), or ``"output"``
    where there is none; ``value`` is the path. Nothing is left behind: every
    writer of the project writes a temporary file beside the target and renames
    it (:mod:`seamless.outputs`).
    """

    def __init__(self, flag: str | None, path: Any, reason: str) -> None:
        super().__init__(flag or "output", str(path), reason)


def _short(value: Any, limit: int = 80) -> str:
    try:
        text = repr(value)
    except RecursionError:
        return "<a deeply nested value>"
    return text if len(text) <= limit else text[: limit - 3] + "..."
