"""``swarmpath report bbob --db STORE [--db ...] --out DIR``: the COCO-style suite report
(runtime ECDFs per BBOB group, ERT with bootstrap intervals, fixed-budget errors, the
ranking with its critical difference) of every solver in the stores; ``swarmpath report``
without it still writes the paper report."""

from __future__ import annotations

import argparse
import time
from typing import Any

from ._options import output_dir

__all__ = ["add_suite"]


def _cmd_suite(args: argparse.Namespace) -> int:
    from ..harness import expand_stores
    from ..report import suite_report

    t0, c0 = time.perf_counter(), time.process_time()
    readme = suite_report(expand_stores(args.db), args.out, n_boot=args.bootstrap)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"wrote {readme} ({wall:.1f} s, {cpu:.1f} CPU-s)")
    return 0


def add_suite(report: argparse.ArgumentParser) -> None:
    """Give ``report`` the optional subcommand ``bbob``."""
    sub = report.add_subparsers(
        dest="suite", metavar="SUITE", parser_class=type(report), required=False
    )
    p: Any = sub.add_parser(
        "bbob",
        help="a COCO-style report of BBOB stores (no study is run)",
        description="Read the stores and write DIR/README.md with runtime ECDFs over all "
        "functions and per BBOB group, ERT per target with 95%% bootstrap intervals, errors "
        "at fixed budgets and the ranking with its Nemenyi critical difference (functions "
        "as blocks), as PNG figures and CSV tables, for every solver in the stores.",
    )
    p.add_argument("--db", required=True, action="append", metavar="FILE",
                   help="a store (repeatable; glob patterns allowed)")  # fmt: skip
    p.add_argument("--out", required=True, type=output_dir, metavar="DIR", help="report folder")
    p.add_argument("--bootstrap", type=int, default=1000, metavar="B",
                   help="bootstrap resamples of each ERT interval")  # fmt: skip
    p.set_defaults(run=_cmd_suite, prog=p.prog)
