"""The API's errors: each says what is wrong and where, and builds its message itself.

Every error here derives from :class:`ApiError` (and so from ``WingmanError``)
and knows nothing of HTTP: ``services.api.http_errors`` maps the categories
below to status codes, in one table.

A ``loc`` is the path to the offending input, as in pydantic: ``("path",
"drone")``, ``("body", "master")``, ``("body", 2, "spec", "side")``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from shared.errors import WingmanError

Loc = tuple[str | int, ...]


class ApiError(WingmanError):
    """Root of the API's errors: one problem, at ``loc``, of kind ``code``."""

    code = "api_error"

    def __init__(self, loc: Loc, message: str) -> None:
        self.loc = loc
        self.message = message
        super().__init__(message)

    @property
    def problems(self) -> list[ApiError]:
        """The single problems this error stands for."""
        return [self]


class ProblemsError(ApiError):
    """Several problems of one category, reported together."""

    code = "problem_group"

    def __init__(self, problems: Sequence[ApiError]) -> None:
        if not problems:
            raise ValueError("a problem group needs at least one problem")
        self._problems = list(problems)
        self.category = type(problems[0])
        super().__init__(problems[0].loc, "; ".join(p.message for p in problems))

    @property
    def problems(self) -> list[ApiError]:
        return list(self._problems)


def raise_all(problems: Iterable[ApiError]) -> None:
    """Raise ``problems`` as one error (a group when there are several); no-op when none."""
    found = list(problems)
    if len(found) == 1:
        raise found[0]
    if found:
        raise ProblemsError(found)


# --- 404: something named does not exist -------------------------------------------------


class NotFoundError(ApiError):
    """Something the request names does not exist."""

    code = "not_found"


class UnknownDroneError(NotFoundError):
    """A drone id that the fleet file does not list."""

    code = "unknown_drone"

    def __init__(self, drone: str, known: Iterable[str], loc: Loc = ("path", "drone")) -> None:
        self.drone = drone
        names = ", ".join(known) or "none"
        super().__init__(loc, f"no drone '{drone}' in the fleet (drones: {names})")


class UnknownBodyError(NotFoundError):
    """A master that is neither a fleet drone nor a fleet body."""

    code = "unknown_body"

    def __init__(self, body: str, known: Iterable[str], loc: Loc) -> None:
        self.body = body
        names = ", ".join(known) or "none"
        super().__init__(
            loc, f"no body '{body}' to follow: a master must be a fleet drone or body ({names})"
        )


class NoAssignmentError(NotFoundError):
    """A drone that has no formation."""

    code = "no_assignment"

    def __init__(self, drone: str, loc: Loc = ("path", "drone")) -> None:
        self.drone = drone
        super().__init__(loc, f"drone '{drone}' has no formation assignment")


class NoPreviousSetError(NotFoundError):
    """A restore with no earlier set of formations kept."""

    code = "no_previous_set"

    def __init__(self) -> None:
        super().__init__(("path",), "no earlier set of formations is kept: nothing to restore")


class NoMocapStatusError(NotFoundError):
    """No MocapStatus heard yet."""

    code = "no_mocap_status"

    def __init__(self) -> None:
        super().__init__(("path",), "no mocap status heard yet: is `wingman mocap` running?")


# --- 422: the request itself is wrong -----------------------------------------------------


class InvalidFormationError(ApiError):
    """An assignment that is wrong on its own, whatever the rest of the graph."""

    code = "invalid_formation"


class InvalidSpecError(InvalidFormationError):
    """A spec that the FormationSpec model refuses; ``code`` is the model's kind of error
    (``finite_number``, ``extra_forbidden``, ``formation_shape``, ...)."""

    def __init__(self, loc: Loc, message: str, kind: str) -> None:
        super().__init__(loc, message)
        self.code = kind


class SelfMasterError(InvalidFormationError):
    """A drone asked to follow itself."""

    code = "self_master"

    def __init__(self, drone: str, loc: Loc) -> None:
        self.drone = drone
        super().__init__(loc, f"drone '{drone}' cannot be its own master")


class TooCloseError(InvalidFormationError):
    """A goal nearer the master than the fleet's minimum separation."""

    code = "too_close"

    def __init__(
        self, drone: str, master: str, distance_m: float, min_separation_m: float, loc: Loc
    ) -> None:
        self.distance_m = distance_m
        super().__init__(
            loc,
            f"the goal of '{drone}' would be {distance_m:.3f} m from master '{master}' "
            f"(hypot of distance_m and altitude_offset_m), below the fleet's "
            f"min_separation_m of {min_separation_m} m",
        )


class DuplicateDroneError(InvalidFormationError):
    """One drone named twice in one batch."""

    code = "duplicate_drone"

    def __init__(self, drone: str, first_index: int, loc: Loc) -> None:
        super().__init__(
            loc, f"drone '{drone}' is already assigned by item {first_index} of this batch"
        )


# --- 409: the request conflicts with the formation graph ----------------------------------


class FormationConflictError(ApiError):
    """An assignment that is fine alone but breaks the graph it would join."""

    code = "formation_conflict"


class CycleError(FormationConflictError):
    """Masters that would follow each other round a loop."""

    code = "cycle"

    def __init__(self, cycle: Sequence[str], loc: Loc) -> None:
        self.cycle = list(cycle)
        path = " -> ".join([*cycle, cycle[0]])
        super().__init__(loc, f"the assignment closes a cycle of masters: {path}")


class ChainTooDeepError(FormationConflictError):
    """A chain of masters longer than the fleet's max_chain_depth."""

    code = "chain_too_deep"

    def __init__(self, chain: Sequence[str], max_depth: int, loc: Loc) -> None:
        self.chain = list(chain)
        depth = len(chain) - 1
        super().__init__(
            loc,
            f"the chain {' -> '.join(chain)} would be {depth} links deep, "
            f"above the fleet's max_chain_depth of {max_depth}",
        )


class SlotTakenError(FormationConflictError):
    """Two slaves on the same side of the same master."""

    code = "slot_taken"

    def __init__(self, drone: str, master: str, side: str, others: Sequence[str], loc: Loc) -> None:
        self.others = list(others)
        super().__init__(
            loc,
            f"the {side} slot of '{master}' is taken by {', '.join(repr(o) for o in others)}; "
            f"'{drone}' cannot hold it too",
        )


# --- 401 ----------------------------------------------------------------------------------


class UnauthorizedError(ApiError):
    """A mutating request without the right bearer token."""

    code = "unauthorized"

    def __init__(self, reason: str) -> None:
        super().__init__(("header", "Authorization"), reason)


# --- 503: a part the request needs is down ------------------------------------------------


class UnavailableError(ApiError):
    """The request is right but cannot be carried out now; nothing was done."""

    code = "unavailable"


class NotConnectedError(UnavailableError):
    """The Zenoh session is not up, so nothing can be sent."""

    code = "not_connected"

    def __init__(self, what: str) -> None:
        super().__init__((), f"cannot {what}: the Zenoh session is not up; nothing was sent")


class GatewayDownError(UnavailableError):
    """A command to a drone whose gateway holds no liveliness token: no one would fly it."""

    code = "gateway_down"

    def __init__(self, drone: str, mode: str, loc: Loc = ("path", "drone")) -> None:
        self.drone = drone
        super().__init__(
            loc, f"cannot send '{mode}': the gateway of {drone} is not running; nothing was sent"
        )


class LinkLostError(UnavailableError):
    """A command to a drone whose gateway reports its link lost (no navdata)."""

    code = "link_lost"

    def __init__(self, drone: str, mode: str, loc: Loc = ("path", "drone")) -> None:
        self.drone = drone
        super().__init__(
            loc,
            f"cannot send '{mode}': link lost to {drone} (its gateway hears no navdata); "
            "nothing was sent",
        )


class StoreWriteError(UnavailableError):
    """A write to the SQLite store failed and was rolled back."""

    code = "store_write_failed"

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(
            (), f"could not {what}: the database write failed ({reason}); nothing was changed"
        )


# --- start-up -----------------------------------------------------------------------------


class ApiSettingsError(WingmanError):
    """The API's settings are unsafe or invalid; the API does not start."""

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        super().__init__("refusing to start the API:\n" + "\n".join(f"  {p}" for p in problems))
