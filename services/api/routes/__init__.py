"""One router per resource."""

from services.api.routes import (
    audit,
    drones,
    fleet,
    formations,
    goals,
    health,
    mocap,
    page,
    stream,
)

__all__ = ["audit", "drones", "fleet", "formations", "goals", "health", "mocap", "page", "stream"]
