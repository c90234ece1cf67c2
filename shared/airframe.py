"""The AR.Drone airframe: how a normalised command moves the drone.

One model, three readers: the simulator flies it (``services/sim/dynamics.py``),
the ``default`` law's predictor replays it (``shared/laws/default.py``) and the
controller's guards project a command with it (``services/controller/guards.py``).
A drone's numbers come from the fleet file (``sim.drone.dynamics`` and its
per-drone ``sim.overrides``, :meth:`shared.fleet.Fleet.airframe`), so the three
never disagree. The defaults follow the model tum_ardrone identified on real
AR.Drones (``docs/protocol.md``, "Simulator").
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class Airframe(BaseModel):
    """The AR.Drone's response to a command (first-order lags, linear drag, a dead time)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    dead_time_ms: float = Field(
        default=100.0, ge=0, le=1000, description="delay from command to airframe, ms"
    )
    euler_angle_max_rad: float = Field(
        default=0.21,
        gt=0,
        le=0.52,
        description="tilt at PCMD roll/pitch = 1, rad (the drone's control:euler_angle_max)",
    )
    tilt_tau_s: float = Field(default=0.14, gt=0, description="first-order lag of the tilt, s")
    drag_tau_s: float = Field(
        default=1.72, gt=0, description="horizontal drag: acceleration -v / drag_tau_s, s"
    )
    vz_max_m_s: float = Field(
        default=0.7, gt=0, description="climb rate at gaz = 1, m/s (control:control_vz_max)"
    )
    vz_tau_s: float = Field(default=0.7, gt=0, description="first-order lag of the climb rate, s")
    yaw_rate_max_deg_s: float = Field(
        default=100.0, gt=0, description="yaw rate at PCMD yaw = 1, deg/s (control:control_yaw)"
    )
    yaw_tau_s: float = Field(default=0.05, gt=0, description="first-order lag of the yaw rate, s")
    hover_brake_tau_s: float = Field(
        default=0.5,
        gt=0,
        description="hover mode brakes to the drift bias with this time constant, s",
    )
    gravity_m_s2: float = Field(default=9.81, gt=0, description="m/s^2")

    @property
    def dead_time_s(self) -> float:
        """``dead_time_ms`` in s."""
        return self.dead_time_ms / 1000.0

    @property
    def yaw_rate_max_rad_s(self) -> float:
        """``yaw_rate_max_deg_s`` in rad/s."""
        return math.radians(self.yaw_rate_max_deg_s)
