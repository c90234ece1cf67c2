"""The ``wingman`` command: one subcommand per process role.

Each role lives in ``services/<role>/main.py`` (``services.<role>.main``) and
exposes two functions::

    def configure(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...

Modules are imported only when their subcommand runs, so ``wingman --help``
stays fast and one role's dependencies never load in another's process.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

#: subcommand -> (module, one-line help)
ROLES: dict[str, tuple[str, str]] = {
    "router": ("services.router.main", "run a Zenoh router (a Python session in router mode)"),
    "controller": ("services.controller.main", "fly one drone in formation behind its master"),
}


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    """The top-level parser; only the chosen role's module is imported."""
    parser = argparse.ArgumentParser(
        prog="wingman",
        description="Quadcopter formation flight under motion capture.",
    )
    parser.add_argument(
        "--log-level", default="INFO", help="logging level (DEBUG, INFO, WARNING, ...)"
    )
    sub = parser.add_subparsers(dest="role", metavar="ROLE", required=True)
    chosen = next((a for a in argv if a in ROLES), None)
    for name, (module_name, help_text) in ROLES.items():
        role_parser = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(module_name)
            module.configure(role_parser)
            role_parser.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wingman`` console script."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(args_list)
    args = parser.parse_args(args_list)
    logging.basicConfig(
        level=args.log_level.upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
