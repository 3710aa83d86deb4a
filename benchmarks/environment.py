"""The machine and package versions that every benchmark report states."""

from __future__ import annotations

import datetime as _dt
import os
import platform
from importlib import metadata

__all__ = ["environment", "environment_markdown"]

PACKAGES = ("numpy", "scipy", "scikit-learn", "highspy", "pyomo", "casadi", "cyipopt", "matplotlib", "pandas", "dask")


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, str]:
    """Python, package versions, CPU, core count and a UTC timestamp."""
    env = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu(),
        "cores": str(os.cpu_count()),
        "timestamp_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    for name in PACKAGES:
        try:
            env[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return env


def environment_markdown(env: dict[str, str] | None = None) -> str:
    """The environment as a Markdown list."""
    env = env or environment()
    return "\n".join(f"- {k}: {v}" for k, v in env.items())
