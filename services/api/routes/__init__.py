"""One router per resource."""

from services.api.routes import audit, drones, fleet, formations, health, stream

__all__ = ["audit", "drones", "fleet", "formations", "health", "stream"]
