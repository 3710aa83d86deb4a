"""Optional modules that register themselves (planners, subcommands) when imported."""

from __future__ import annotations

import importlib
from collections.abc import Iterable

__all__ = ["import_present"]


def import_present(modules: Iterable[str]) -> None:
    """Import each module that exists; a missing one is skipped, any other error raised."""
    for mod in modules:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
