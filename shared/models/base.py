"""What every message shares: strict validation and finite numbers only."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

#: A point or vector, m (or m/s), world frame unless a field says otherwise.
Vec3 = tuple[float, float, float]
#: A unit quaternion, (x, y, z, w).
Quaternion = tuple[float, float, float, float]
#: Integer nanoseconds since the Unix epoch.
StampNs = Annotated[int, Field(ge=0, description="ns since the Unix epoch")]
#: A drone or body id as it appears in keys: no '/', '*', '$', '?', '#' or spaces.
BodyId = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$")]


class Message(BaseModel):
    """Base of every model that crosses a process boundary.

    Unknown fields are refused, and NaN or infinity is refused in every float,
    so nothing non-finite is ever put on the wire or accepted from it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
