"""The Zenoh key space. Every key starts with a configurable prefix (``wingman``),
so that two fleets can share one Zenoh network.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_PREFIX = "wingman"


@dataclass(frozen=True)
class Keys:
    """Key expressions under one prefix. Each method names one key of the public interface."""

    prefix: str = DEFAULT_PREFIX

    def mocap_frame(self) -> str:
        """Every body of a frame (``MocapFrame``), from mocap ingestion."""
        return f"{self.prefix}/mocap/frame"

    def mocap_status(self) -> str:
        """Ingestion's rate, jitter and drop counters."""
        return f"{self.prefix}/mocap/status"

    def body_pose(self, body: str = "*") -> str:
        """One body's pose (``BodyPose``), from mocap ingestion."""
        return f"{self.prefix}/bodies/{body}/pose"

    def command(self, drone: str = "*") -> str:
        """Commands to a drone (``FlightCommand``), from its controller and the API."""
        return f"{self.prefix}/drones/{drone}/cmd"

    def telemetry(self, drone: str = "*") -> str:
        """A drone's navdata (``Telemetry``), from its gateway."""
        return f"{self.prefix}/drones/{drone}/telemetry"

    def formation_status(self, drone: str = "*") -> str:
        """How a slave holds its formation (``FormationStatus``), from its controller."""
        return f"{self.prefix}/drones/{drone}/formation/status"

    def formation(self, drone: str = "*") -> str:
        """A slave's assignment (``FormationAssignment``), from the API; also a queryable."""
        return f"{self.prefix}/formations/{drone}"

    def sim_truth(self) -> str:
        """Ground truth of every simulated body (``SimTruth``), from the simulator only."""
        return f"{self.prefix}/sim/truth"

    def sim_pointer_set(self) -> str:
        """Where the simulated pointer is moved live (``PointerSet``), to the simulator."""
        return f"{self.prefix}/sim/pointer/set"

    def sim_events(self) -> str:
        """Transitions inside the simulator (``SimEvent``): PCMD flags, occlusions."""
        return f"{self.prefix}/sim/events"

    def sim_occlude(self) -> str:
        """Lose a simulated body from the mocap now (``SimOcclude``), to the simulator."""
        return f"{self.prefix}/sim/occlude"

    def alive(self, role: str = "*", ident: str = "*") -> str:
        """A liveliness token per process."""
        return f"{self.prefix}/alive/{role}/{ident}"

    def all(self) -> str:
        """Every Wingman key under this prefix."""
        return f"{self.prefix}/**"
