"""The machine and package versions that every benchmark report states."""

from __future__ import annotations

import datetime as _dt
import os
import platform
from importlib import metadata

__all__ = ["environment", "environment_markdown", "solver_versions"]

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


def _casadi_library_version(stem: str) -> str | None:
    """Version of a solver library bundled in the CasADi wheel, read from its file name.

    The wheel ships e.g. ``libipopt.so.3.14.19``; the longest dotted suffix is
    the library's version (for Bonmin this is the libtool version of
    ``libbonmin``, stated as such).
    """
    try:
        import casadi
    except ImportError:
        return None
    folder = os.path.dirname(casadi.__file__)
    best = None
    for name in os.listdir(folder):
        if name.startswith(f"lib{stem}.so."):
            version = name[len(f"lib{stem}.so."):]
            if best is None or len(version) > len(best):
                best = version
    return best


def _pkg_config_version(package: str) -> str | None:
    import subprocess

    try:
        out = subprocess.run(["pkg-config", "--modversion", package], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def solver_versions() -> dict[str, str]:
    """Versions of the solvers themselves: HiGHS, CasADi's Ipopt and Bonmin, Debian's Ipopt."""
    out: dict[str, str] = {}
    try:
        import highspy

        out["highs"] = f"{highspy.HIGHS_VERSION_MAJOR}.{highspy.HIGHS_VERSION_MINOR}.{highspy.HIGHS_VERSION_PATCH}"
    except Exception:  # noqa: BLE001 - a missing or odd highspy must not stop a report
        pass
    ipopt = _casadi_library_version("ipopt")
    if ipopt:
        out["ipopt_casadi"] = ipopt
    bonmin = _casadi_library_version("bonmin")
    if bonmin:
        out["bonmin_casadi_lib"] = bonmin
    debian = _pkg_config_version("ipopt")
    if debian:
        out["ipopt_debian"] = debian
    return out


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
    env.update(solver_versions())
    return env


def environment_markdown(env: dict[str, str] | None = None) -> str:
    """The environment as a Markdown list."""
    env = env or environment()
    return "\n".join(f"- {k}: {v}" for k, v in env.items())
