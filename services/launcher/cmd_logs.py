"""``wingman logs SERVICE [-f]``: one service's output, from the run-state directory."""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path
from typing import BinaryIO

from services.launcher.errors import LauncherError
from services.launcher.project import add_file_arguments, find_project
from services.launcher.state import RunDir


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman logs``'s options."""
    parser.description = "Print (and with -f follow) one service's output."
    add_file_arguments(parser, short_file=False)
    parser.add_argument("service", metavar="SERVICE", help="e.g. gateway-d1 (see `wingman ps`)")
    parser.add_argument(
        "-f", "--follow", action="store_true", help="keep printing new lines until `up` ends"
    )
    parser.add_argument(
        "-n", "--tail", type=int, default=None, metavar="N", help="only the last N lines first"
    )


def _last_lines(src: BinaryIO, count: int | None) -> bytes:
    if count is None:
        return src.read()
    kept: collections.deque[bytes] = collections.deque(maxlen=max(count, 0))
    for line in src:
        kept.append(line)
    return b"".join(kept)


def follow(
    path: Path,
    rundir: RunDir,
    out: BinaryIO,
    *,
    tail: int | None = None,
    poll: float = 0.1,
) -> None:
    """Print ``path`` and what is appended to it, until the launcher has ended.
    A new ``up`` replaces the file: the new one is followed from its start."""
    src = open(path, "rb")  # noqa: SIM115 (swapped when the file is replaced)
    try:
        out.write(_last_lines(src, tail))
        out.flush()
        while True:
            chunk = src.read(65536)
            if chunk:
                out.write(chunk)
                out.flush()
                continue
            try:
                current = os.stat(path)
            except FileNotFoundError:
                current = None
            if current is not None and current.st_ino != os.fstat(src.fileno()).st_ino:
                src.close()
                src = open(path, "rb")  # noqa: SIM115
                continue
            if not rundir.running():
                rest = src.read()
                if rest:
                    out.write(rest)
                    out.flush()
                return
            time.sleep(poll)
    finally:
        src.close()


def run(args: argparse.Namespace) -> int:
    """``wingman logs``."""
    try:
        rundir = find_project(args)
    except LauncherError as exc:
        print(f"wingman logs: {exc}", file=sys.stderr)
        return 1
    path = rundir.log_path(args.service)
    if not path.is_file():
        state = rundir.read()
        known = ", ".join(state.services if state is not None else ()) or "none"
        print(
            f"wingman logs: project '{rundir.project}' has no service '{args.service}' "
            f"(known: {known})",
            file=sys.stderr,
        )
        return 1
    out = sys.stdout.buffer
    try:
        if args.follow:
            follow(path, rundir, out, tail=args.tail)
        else:
            with open(path, "rb") as src:
                out.write(_last_lines(src, args.tail))
            out.flush()
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        return 0
    return 0
