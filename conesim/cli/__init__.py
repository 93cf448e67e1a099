"""``conesim``: the command line.

Exit codes: 0 success, 1 a failed check (e.g. an unsuccessful run with ``--check``, a
regression), 2 bad input (a malformed scenario, a missing file).

Each verb lives in its own module of this package (:mod:`~conesim.cli.run`,
:mod:`~conesim.cli.sweep`, :mod:`~conesim.cli.perception`); the work behind them in
:mod:`conesim.tools`.
"""

from __future__ import annotations

import argparse
import sys

from conesim.cli.common import (
    EXIT_BAD_INPUT,
    OneLineParser,
    UserError,
    install_signal_handlers,
    interrupt_exit_code,
    setup_gl,
)
from conesim.cli.perception import add_perception_verbs
from conesim.cli.run import add_run_verbs
from conesim.cli.sweep import add_sweep_verb


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="conesim",
        description="Closed-loop LiDAR + camera cone-slalom testbed on MuJoCo.",
    )
    sub = p.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    add_run_verbs(sub)  # run, validate
    add_sweep_verb(sub)
    add_perception_verbs(sub)  # dataset, train, eval-classifiers, eval-detection
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``conesim`` console script."""
    setup_gl()
    install_signal_handlers()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UserError as e:
        print(f"conesim: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (common.Terminated)
        print("conesim: interrupted", file=sys.stderr)
        return interrupt_exit_code(e)


if __name__ == "__main__":
    sys.exit(main())
