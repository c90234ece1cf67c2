"""``wingman status``: the fleet as a table, through the API."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from services.client.http import add_client_arguments, client_from
from services.client.output import age, table
from shared.errors import WingmanError

HEADERS = ["DRONE", "LINK", "BATT", "FLYING", "POSE", "FOLLOWS", "STATE", "|T| m", "SERVICES"]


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
        ",".join(s["role"] for s in drone.get("services", [])) or "-",
    ]


def run(args: argparse.Namespace) -> int:
    client = client_from(args)
    try:
        drones = client.get("/api/v1/drones")
        fleet = client.get("/api/v1/fleet")
    except WingmanError as err:
        print(f"wingman status: {err}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"drones": drones, "fleet": fleet}, indent=2))
        return 0
    print(table(HEADERS, [row(d) for d in drones]))
    services = ", ".join(f"{s['role']}/{s['id']}" for s in fleet["services"]) or "none"
    print(f"\nzenoh: {'up' if fleet['zenoh_ready'] else 'DOWN'}; services alive: {services}")
    return 0
