"""``python -m bench.latency --profile``: stamps inside the controller and the gateway.

Put on the children's PYTHONPATH by the benchmark only (never in a service's
own environment): Python imports ``sitecustomize`` at start-up, and this one
wraps, in ``wingman controller`` and ``wingman gateway`` processes,
``shared.bus.decode`` (each MocapFrame and FlightCommand received), the
controller's ``_publish_command`` and the gateway's ``on_command``, recording
``time.time_ns()`` around each; at exit the records go to
``$WINGMAN_BENCH_PROBE/<pid>.json``. The services' code is not changed.
"""

from __future__ import annotations

import atexit
import json
import os
import sys
import time
from typing import Any


def _install(out_dir: str) -> None:
    role = "controller" if "controller" in sys.argv else "gateway" if "gateway" in sys.argv else ""
    if not role:
        return
    records: list[tuple[object, ...]] = []
    path = os.path.join(out_dir, f"{role}-{os.getpid()}.json")
    atexit.register(lambda: json.dump(records, open(path, "w")))  # noqa: SIM115

    import shared.bus as bus

    decode = bus.decode

    def timed_decode(model: type[Any], payload: bytes) -> Any:
        t0 = time.time_ns()
        message = decode(model, payload)
        t1 = time.time_ns()
        if model.__name__ == "MocapFrame":
            records.append(("frame", message.frame_seq, t0, t1))
        elif model.__name__ == "FlightCommand":
            records.append(("command_in", message.frame_seq, t0, t1))
        return message

    bus.decode = timed_decode
    if role == "controller":
        from services.controller import loop
        from shared.models import FlightMode

        publish = loop.Controller._publish_command

        def timed_publish(
            self: loop.Controller,
            now: int,
            mode: FlightMode,
            u: tuple[float, float, float, float],
            frame_seq: int | None,
        ) -> None:
            t0 = time.time_ns()
            publish(self, now, mode, u, frame_seq)
            records.append(("command_out", frame_seq, t0, time.time_ns()))

        loop.Controller._publish_command = timed_publish  # type: ignore[method-assign]  # the probe wraps it
    else:
        from services.gateway import gateway as main
        from shared.models import FlightCommand

        def timed_on_command(self: main.Gateway, command: FlightCommand) -> None:
            t0 = time.time_ns()
            with self.lock:
                t1 = time.time_ns()
                datagrams = self.session.on_command(command, time.monotonic_ns(), time.time_ns())
                t2 = time.time_ns()
                self._send_at(datagrams)
                t3 = time.time_ns()
            records.append(("sent", command.frame_seq, t0, t1, t2, t3))

        main.Gateway.on_command = timed_on_command  # type: ignore[method-assign]  # the probe wraps it


if os.environ.get("WINGMAN_BENCH_PROBE"):
    try:
        _install(os.environ["WINGMAN_BENCH_PROBE"])
    except Exception as exc:  # a probe must never stop a service
        print(f"bench probe not installed: {exc}", file=sys.stderr)
