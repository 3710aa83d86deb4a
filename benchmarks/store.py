"""Results of a benchmark run: one row per task, written atomically, resumable.

Each finished task is one Parquet file, ``rows/<key>.parquet``, written to a
temporary name and renamed into place, so a run killed at any moment leaves
only whole rows. :meth:`ResultStore.export` gathers them into
``results.parquet`` and ``results.csv``. A rerun reads ``rows/`` to skip
finished tasks.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Mapping

import pandas as pd

__all__ = ["ResultStore", "COLUMNS"]

#: Columns in the order reports and CSV use; rows may carry more (the environment).
COLUMNS = (
    "key", "config", "family", "instance", "K", "M", "instance_seed", "sweep_param", "sweep_value",
    "method", "label", "options", "time_limit_s", "repetition", "status", "solver_status",
    "completion_time", "lower_bound", "upper_bound", "gap", "nodes", "wall_s", "task_wall_s", "error",
    "finished_utc", "load_1m", "recipe", "extra", "trace",
)
_FLOATS = ("completion_time", "lower_bound", "upper_bound", "gap", "wall_s", "task_wall_s", "sweep_value",
           "time_limit_s", "load_1m")
_INTS = ("K", "M", "instance_seed", "nodes", "repetition")


def _frame(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(list(rows))
    for c in COLUMNS:
        if c not in df:
            df[c] = None
    for c in _FLOATS:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    for c in _INTS:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("Int64")
    rest = sorted(c for c in df.columns if c not in COLUMNS)
    for c in rest + ["sweep_param", "error", "solver_status", "extra", "trace", "recipe", "finished_utc"]:
        df[c] = df[c].astype("string")
    return df[list(COLUMNS) + rest]


class ResultStore:
    """The results folder of one run."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.rows_dir = self.out / "rows"  # made by the first row written

    def write(self, row: Mapping[str, Any]) -> None:
        """Store one finished task (replacing an earlier row of the same key)."""
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        path = self.rows_dir / f"{row['key']}.parquet"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        _frame([row]).to_parquet(tmp, index=False)
        os.replace(tmp, path)

    def statuses(self) -> dict[str, str]:
        """Key -> status of every stored row."""
        out = {}
        for p in self.rows_dir.glob("*.parquet"):
            out[p.stem] = str(pd.read_parquet(p, columns=["status"])["status"].iloc[0])
        return out

    def frame(self) -> pd.DataFrame:
        """Every stored row."""
        parts = [pd.read_parquet(p) for p in sorted(self.rows_dir.glob("*.parquet"))]
        if not parts:
            return _frame([])
        return _frame(pd.concat(parts, ignore_index=True).to_dict("records"))

    def export(self, keys: Iterable[str] | None = None) -> pd.DataFrame:
        """Write ``results.parquet`` and ``results.csv`` (rows of ``keys`` only, if given)."""
        df = self.frame()
        if keys is not None:
            wanted = set(keys)
            df = df[df["key"].isin(wanted)]
        df = df.sort_values(["family", "instance", "label", "repetition", "key"]).reset_index(drop=True)
        self.out.mkdir(parents=True, exist_ok=True)
        for name, write in (("results.parquet", lambda p: df.to_parquet(p, index=False)),
                            ("results.csv", lambda p: df.drop(columns=["trace", "recipe"]).to_csv(p, index=False))):
            tmp = self.out / f".{name}.tmp"
            write(tmp)
            os.replace(tmp, self.out / name)
        return df
