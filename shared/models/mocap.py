"""How mocap ingestion is doing (key ``wingman/mocap/status``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from shared.models.base import BodyId, Message, StampNs


class MocapStatus(Message):
    """Ingestion's rate, jitter and counters, published about once a second."""

    v: Literal[1] = 1
    stamp_ns: StampNs
    source: str = Field(description="the mocap backend, e.g. 'optitrack' or 'replay'")
    connected: bool = Field(description="frames have arrived within stale_after_ms")
    frames: int = Field(ge=0, description="frames ingested since start")
    rate_hz: float = Field(ge=0, description="frames per second over the last window")
    jitter_ms: float = Field(ge=0, description="std. dev. of the frame interval, last window, ms")
    dropped_frames: int = Field(
        ge=0,
        description="frames missed since start, estimated from gaps past 1/rate_hz, less "
        "the late ones that then came bunched",
    )
    nonfinite: int = Field(ge=0, description="body readings dropped for NaN/inf, since start")
    jumps: int = Field(ge=0, description="body readings gated as jumps, since start")
    tracked: list[BodyId] = Field(default_factory=list, description="bodies tracked now")
    untracked: list[BodyId] = Field(
        default_factory=list, description="fleet bodies stale, gated or never seen"
    )
    unknown: list[str] = Field(
        default_factory=list, description="rigid-body names in the stream but not in the fleet"
    )
    marker_spans_m: dict[BodyId, Annotated[float, Field(ge=0)]] = Field(
        default_factory=dict,
        description="per body, m: the distance between its two formation markers in the mocap "
        "system's rigid-body model (the two nearest where the fleet file puts them); only "
        "sources that serve models with markers (optitrack, NatNet 3.0+) fill it",
    )
