"""``seamless reproduce``: the paper's simulation (``benchmarks/reproduce.py``)."""

from __future__ import annotations

import argparse

from seamless.cli import EXIT_OK, register


def _add(p: argparse.ArgumentParser) -> None:
    p.add_argument("args", nargs=argparse.REMAINDER,
                   help="options of python -m benchmarks.reproduce (--out, --seeds, --experiments, --workers, --quick, --fresh)")


def _run(args: argparse.Namespace) -> int:
    from benchmarks.reproduce import main

    main(args.args)
    return EXIT_OK


register("reproduce", "reproduce the paper's simulation (section IV) into results/reproduction", _add, _run)
