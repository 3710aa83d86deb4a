"""Reading TSPLIB ``EUC_2D`` instances.

A TSPLIB file is a header of ``KEY : VALUE`` lines followed by a
``NODE_COORD_SECTION`` of ``index x y`` lines and an optional ``EOF``. For
``EDGE_WEIGHT_TYPE : EUC_2D`` the distance between nodes ``i`` and ``j`` is

.. math:: d_{ij} = \\operatorname{nint}\\left(\\sqrt{(x_i - x_j)^2 + (y_i - y_j)^2}\\right),
          \\qquad \\operatorname{nint}(v) = \\lfloor v + 0.5 \\rfloor,

TSPLIB's ``(int) (sqrt(xd*xd + yd*yd) + 0.5)``. The optimal tour lengths
published with TSPLIB refer to these integer distances.
"""

from __future__ import annotations

import re
from os import PathLike
from pathlib import Path

import numpy as np

from seamless.errors import InputError, UnreadableInput

__all__ = ["load_tsplib", "euc_2d_matrix"]

_OPTIMUM = re.compile(
    r"optim(?:al|um)\s+(?:tour\s+)?(?:length|value|cost)?\s*(?:is|[:=])?\s*(\d+)",
    re.IGNORECASE,
)


def load_tsplib(path: str | PathLike[str]) -> tuple[str, np.ndarray, int | None]:
    """Read a TSPLIB ``EUC_2D`` instance.

    Parameters
    ----------
    path
        A ``.tsp`` file with ``EDGE_WEIGHT_TYPE : EUC_2D`` and a
        ``NODE_COORD_SECTION``.

    Returns
    -------
    tuple
        ``(name, points, optimum)``: the ``NAME`` field (the file stem if
        absent), the coordinates as a float ``(n, 2)`` array in file order
        (node ``k`` of the file is row ``k - 1``), and the optimal tour length
        stated in a ``COMMENT`` line (``"... optimal tour length 426 ..."``),
        or ``None`` if no comment states one.

    Raises
    ------
    UnreadableInput
        If the file is not an ``EUC_2D`` TSPLIB file of the form above.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UnreadableInput("path", str(path), f"cannot be read ({exc})") from exc

    header: dict[str, str] = {}
    comments: list[str] = []
    body_start = None
    for k, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        key = line.split(":", 1)[0].strip().upper()
        if key == "NODE_COORD_SECTION":
            body_start = k + 1
            break
        if key == "EOF":
            break
        if ":" not in line:
            raise UnreadableInput(f"{path.name}:{k + 1}", line, "is not a 'KEY : VALUE' header line")
        value = line.split(":", 1)[1].strip()
        if key == "COMMENT":
            comments.append(value)
        else:
            header[key] = value

    weight_type = header.get("EDGE_WEIGHT_TYPE", "")
    if weight_type.upper() != "EUC_2D":
        raise UnreadableInput("EDGE_WEIGHT_TYPE", weight_type or None, "only EUC_2D is supported")
    if body_start is None:
        raise UnreadableInput("NODE_COORD_SECTION", None, f"missing in {path.name}")
    try:
        n = int(header["DIMENSION"])
    except (KeyError, ValueError):
        raise UnreadableInput("DIMENSION", header.get("DIMENSION"), "must be a non-negative integer") from None
    if n < 0:
        raise UnreadableInput("DIMENSION", n, "must be a non-negative integer")

    points = np.full((n, 2), np.nan)
    seen = np.zeros(n, dtype=bool)
    for k in range(body_start, len(lines)):
        line = lines[k].strip()
        if not line:
            continue
        if line.upper() == "EOF" or line[0].isalpha():
            break
        fields = line.split()
        try:
            index, x, y = int(fields[0]), float(fields[1]), float(fields[2])
        except (IndexError, ValueError):
            raise UnreadableInput(f"{path.name}:{k + 1}", line, "is not an 'index x y' line") from None
        if not 1 <= index <= n or seen[index - 1]:
            raise UnreadableInput(f"{path.name}:{k + 1}", index, f"node index must be new and in 1..{n}")
        seen[index - 1] = True
        points[index - 1] = (x, y)
    if not seen.all():
        raise UnreadableInput("NODE_COORD_SECTION", int(seen.sum()), f"expected {n} nodes")

    optimum = None
    for comment in comments:
        match = _OPTIMUM.search(comment)
        if match:
            optimum = int(match.group(1))
            break
    return header.get("NAME", path.stem), points, optimum


def euc_2d_matrix(points: np.ndarray) -> np.ndarray:
    """TSPLIB ``EUC_2D`` distance matrix, ``d_ij = floor(||p_i - p_j|| + 0.5)``.

    Parameters
    ----------
    points
        ``(n, 2)`` array of finite coordinates.

    Returns
    -------
    numpy.ndarray
        ``(n, n)`` symmetric ``int64`` matrix with a zero diagonal.

    Examples
    --------
    >>> euc_2d_matrix(np.array([[0.0, 0.0], [3.0, 4.0], [1.0, 1.0]])).tolist()
    [[0, 5, 1], [5, 0, 4], [1, 4, 0]]
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError("points", p.shape, "must have shape (n, 2)")
    if not np.isfinite(p).all():
        raise InputError("points", p, "must be finite")
    diff = p[:, None, :] - p[None, :, :]
    return np.floor(np.sqrt((diff**2).sum(axis=-1)) + 0.5).astype(np.int64)
