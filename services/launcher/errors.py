"""The launcher's own error (a :class:`shared.errors.WingmanError`)."""

from __future__ import annotations

from shared.errors import WingmanError


class LauncherError(WingmanError):
    """The launcher cannot do what was asked (already running, nothing to stop, ...)."""

    def __init__(self, message: str) -> None:
        self.message = message
        super().__init__(message)
