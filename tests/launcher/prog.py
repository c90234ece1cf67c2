"""A configurable stand-in service for the launcher's tests (run with sys.executable).

Writes what happens to it to a journal file, one line per event:
``start NAME PID``, ``saw PATH yes|no``, ``term NAME``, ``exit NAME CODE``.
"""

from __future__ import annotations

import argparse
import http.server
import json
import os
import signal
import subprocess
import sys
import threading
import time


def journal(path: str | None, text: str) -> None:
    if path:
        with open(path, "a", encoding="utf-8") as f:
            f.write(f"{text} {time.monotonic():.6f}\n")


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--name", default="prog")
    p.add_argument("--journal")
    p.add_argument("--pidfile")
    p.add_argument("--print", dest="lines", action="append", default=[])
    p.add_argument("--require", action="append", default=[], help="journal whether PATH exists")
    p.add_argument("--http", type=int, help="serve GET /healthz and record POSTs on this port")
    p.add_argument("--http-delay", type=float, default=0.0)
    p.add_argument("--ready-file", help="created once the HTTP port is open")
    p.add_argument("--post-log")
    p.add_argument("--exit", type=int, help="exit with this code after --after seconds")
    p.add_argument("--after", type=float, default=0.0)
    p.add_argument("--ignore-term", action="store_true")
    p.add_argument("--grandchild", help="spawn a grandchild that ignores SIGTERM; its pid here")
    p.add_argument("--liveliness", help="declare this Zenoh liveliness token")
    p.add_argument("--connect")
    p.add_argument("--liveliness-delay", type=float, default=0.0)
    a = p.parse_args()

    stop = threading.Event()
    if a.ignore_term:
        signal.signal(signal.SIGTERM, lambda *_: journal(a.journal, f"term {a.name}"))
    else:

        def on_term(*_: object) -> None:
            journal(a.journal, f"term {a.name}")
            stop.set()

        signal.signal(signal.SIGTERM, on_term)

    journal(a.journal, f"start {a.name} {os.getpid()}")
    if a.pidfile:
        with open(a.pidfile + ".tmp", "w") as f:
            f.write(str(os.getpid()))
        os.replace(a.pidfile + ".tmp", a.pidfile)
    for path in a.require:
        journal(a.journal, f"saw {path} {'yes' if os.path.exists(path) else 'no'}")
    for line in a.lines:
        print(line, flush=True)

    if a.grandchild:
        code = (
            "import os, signal, sys, time\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
            f"open({a.grandchild!r} + '.tmp', 'w').write(str(os.getpid()))\n"
            f"os.replace({a.grandchild!r} + '.tmp', {a.grandchild!r})\n"
            "time.sleep(120)\n"
        )
        subprocess.Popen([sys.executable, "-c", code])

    if a.http is not None:

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                self.send_response(200 if self.path == "/healthz" else 404)
                self.end_headers()

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = self.rfile.read(length).decode()
                journal(a.post_log or a.journal, f"post {self.path} {json.dumps(body)}")
                self.send_response(202)
                self.end_headers()

            def log_message(self, *args: object) -> None:
                pass

        def serve() -> None:
            time.sleep(a.http_delay)
            server = http.server.ThreadingHTTPServer(("127.0.0.1", a.http), Handler)
            if a.ready_file:
                open(a.ready_file, "w").close()
            server.serve_forever()

        threading.Thread(target=serve, daemon=True).start()

    token = None
    if a.liveliness:
        import zenoh

        time.sleep(a.liveliness_delay)
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        session = zenoh.open(conf)
        token = session.liveliness().declare_token(a.liveliness)
        journal(a.journal, f"declared {a.name}")

    if a.exit is not None:
        stop.wait(a.after)
        journal(a.journal, f"exit {a.name} {a.exit}")
        return a.exit
    while not stop.wait(0.5):
        pass
    del token
    journal(a.journal, f"exit {a.name} 0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
