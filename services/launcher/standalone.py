"""Run one command module without the ``wingman`` CLI: ``python -m services.launcher.main``."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence


def main(
    prog: str,
    configure: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], int],
    argv: Sequence[str] | None = None,
) -> int:
    """Parse ``argv`` with ``configure``, set logging up as the CLI does, call ``run``."""
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--log-level", default="INFO", help="logging level")
    configure(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    logging.basicConfig(
        level=args.log_level.upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(run(args) or 0)
    except KeyboardInterrupt:
        return 130
