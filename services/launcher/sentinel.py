"""The orphan sentinel: run as ``python -I sentinel.py``, stdlib only, by the launcher.

It reads lines from the launcher on stdin: ``+PGID`` (watch this process
group) and ``-PGID`` (it is gone). When stdin closes, because the launcher
exited or was killed, it SIGKILLs every group still watched and exits. The
services themselves die with the launcher through their parent-death signal;
this catches the grandchildren they spawned, which do not inherit it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys


def main() -> int:
    """Watch until stdin closes, then kill what is left."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    groups: set[int] = set()
    for raw in sys.stdin.buffer:
        line = raw.strip()
        if len(line) < 2 or line[:1] not in (b"+", b"-") or not line[1:].isdigit():
            continue
        pgid = int(line[1:])
        if pgid <= 1:
            continue
        if line[:1] == b"+":
            groups.add(pgid)
        else:
            groups.discard(pgid)
    for pgid in groups:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, signal.SIGKILL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
