"""``wingman status``: the fleet as a table, through the API."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from services.client.http import ApiRequestError, add_client_arguments, client_from
from services.client.output import age, table
from shared.errors import WingmanError

HEADERS = [
    "DRONE", "LINK", "BATT", "FLYING", "POSE", "FOLLOWS", "STATE", "|T| m", "CMD/S", "SERVICES",
]  # fmt: skip


def configure(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the API's JSON")


def row(drone: dict[str, Any]) -> list[str]:
    telemetry = drone.get("telemetry")
    pose = drone.get("pose")
    status = drone.get("formation_status")
    formation = drone.get("formation")
    tm = telemetry["message"] if telemetry else None
    return [
        drone["id"],
        f"{tm['link']} ({age(telemetry['age_s'])})" if telemetry and tm else "-",
        f"{tm['battery_pct']}%" if tm else "-",
        ("yes" if tm["flying"] else "no") + (" EMERGENCY" if tm["emergency"] else "")
        if tm
        else "-",
        (
            ("tracked" if pose["message"]["tracked"] else pose["message"]["quality"])
            + f" ({age(pose['age_s'])})"
        )
        if pose
        else "-",
        f"{formation['spec']['master']} ({formation['spec']['side']})" if formation else "-",
        status["message"]["state"] if status else "-",
        f"{status['message']['distance_m']:.2f}" if status else "-",
        command_rate(status["message"]) if status else "-",
        ",".join(s["role"] for s in drone.get("services", [])) or "-",
    ]


def command_rate(status: dict[str, Any]) -> str:
    """The controller's own commands a second, marked when it falls behind its rate."""
    rate = status.get("command_rate_hz")
    if rate is None:
        return "-"
    return f"{rate:.1f}" + (" BEHIND" if status.get("lagging") else "")


def mocap_line(seen: dict[str, Any] | None) -> str:
    """One line on mocap ingestion: rate, drops, what it tracks."""
    if seen is None:
        return "mocap: no status heard (is `wingman mocap` running?)"
    m = seen["message"]
    dropped = (
        f"{m['dropped_frames']} frames dropped since start"
        if m["dropped_frames"]
        else "none dropped"
    )
    return (
        f"mocap: {m['source']} {'connected' if m['connected'] else 'NOT CONNECTED'}, "
        f"{m['rate_hz']:.1f} Hz, {dropped}; tracked {len(m['tracked'])}, "
        f"untracked {len(m['untracked'])} ({age(seen['age_s'])})"
    )


def run(args: argparse.Namespace) -> int:
    client = client_from(args)
    try:
        drones = client.get("/api/v1/drones")
        fleet = client.get("/api/v1/fleet")
        try:
            mocap = client.get("/api/v1/mocap")
        except ApiRequestError as err:
            if err.status != 404:
                raise
            mocap = None
    except WingmanError as err:
        print(f"wingman status: {err}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"drones": drones, "fleet": fleet, "mocap": mocap}, indent=2))
        return 0
    print(table(HEADERS, [row(d) for d in drones]))
    print(f"\n{mocap_line(mocap)}", end="")
    services = ", ".join(f"{s['role']}/{s['id']}" for s in fleet["services"]) or "none"
    print(f"\nzenoh: {'up' if fleet['zenoh_ready'] else 'DOWN'}; services alive: {services}")
    return 0
