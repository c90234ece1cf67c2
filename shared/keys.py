"""The Zenoh key space. Every key starts with a configurable prefix (``wingman``),
so that two fleets can share one Zenoh network.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_PREFIX = "wingman"
#: The first level of every key under the prefix (``{prefix}/{family}/...``).
FAMILIES = ("mocap", "bodies", "drones", "formations", "sim", "alive")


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
        """A process's liveliness token (``*``: any role, any id)."""
        return self.alive_under(f"{role}/{ident}")

    def alive_all(self) -> str:
        """Every liveliness token under this prefix."""
        return self.alive_under("**")

    def alive_under(self, path: str) -> str:
        """``{prefix}/alive/{path}``: ``path`` is ``role/id`` or a pattern (``sim/*``), as a
        compose health check names it."""
        return f"{self.prefix}/alive/{path}"

    def parse_alive(self, key: str) -> tuple[str, str] | None:
        """(role, id) of a liveliness token's key under this prefix; None for any other key."""
        head = self.alive_under("")
        if not key.startswith(head):
            return None
        role, _, ident = key[len(head) :].partition("/")
        return (role, ident) if ident else None

    def subject(self, key: str, family: str) -> str | None:
        """The id a key of ``family`` names: ``subject("wingman/drones/d1/cmd", "drones")``
        is ``d1`` (``bodies`` for pose keys); None for a key of another family or prefix."""
        rest = self.relative(key)
        if rest is None:
            return None
        head, _, tail = rest.partition("/")
        ident, _, _ = tail.partition("/")
        return ident if head == family and ident else None

    def all(self) -> str:
        """Every Wingman key under this prefix."""
        return f"{self.prefix}/**"

    def all_but_body_poses(self) -> tuple[str, ...]:
        """Key expressions that together match every key under this prefix but the
        bodies' own pose keys, each key by one of them only (so a subscriber to all of
        them hears each sample once): the keys one or two levels under the prefix
        (``mocap/frame``, ``lab/notes``), and the deeper keys of every family here but
        ``bodies``. Not matched: ``bodies/{id}/pose`` (the poses are in each
        ``MocapFrame``), and keys three or more levels deep in a family not named
        here. The recorder hears these (``services/record/main.py``)."""
        p = self.prefix
        deep = [f"{p}/{family}/*/*/**" for family in FAMILIES if family != "bodies"]
        return (f"{p}/*", f"{p}/*/*", *deep, f"{p}/bodies/*/*/*/**")

    def relative(self, key: str) -> str | None:
        """``key`` without this prefix (``bodies/d1/pose``), or None if it is not under it."""
        head = f"{self.prefix}/"
        return key[len(head) :] if key.startswith(head) else None

    def moved(self, key: str, to: Keys) -> str:
        """``key`` under ``to``'s prefix instead of this one; a key not under this one as it is."""
        rest = self.relative(key)
        return key if rest is None else f"{to.prefix}/{rest}"


#: The key space under any prefix: patterns for a recording, whatever prefix it was made with.
ANY_PREFIX = Keys("**")
