"""What the launcher does to the fleet itself: before stopping a real fleet, land it."""

from __future__ import annotations

import logging
import urllib.error
import urllib.request

log = logging.getLogger("wingman.launcher")

LAND_PATH = "/api/v1/fleet/land"


def land_fleet(api_url: str, timeout: float = 2.0) -> bool:
    """POST ``{api_url}/api/v1/fleet/land``; True if the API answered 2xx.

    A failure is logged, never raised: stopping must go on regardless.
    """
    url = api_url.rstrip("/") + LAND_PATH
    request = urllib.request.Request(
        url,
        data=b"{}",
        method="POST",
        headers={"Content-Type": "application/json", "User-Agent": "wingman-launcher"},
    )
    log.info("asking the API to land every drone: POST %s", url)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            log.info("the API accepted the landing request (HTTP %d)", response.status)
            return True
    except urllib.error.HTTPError as exc:
        log.error("the API refused to land the fleet: HTTP %d from %s", exc.code, url)
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", exc)
        log.error("could not ask the API to land the fleet (%s): %s", url, reason)
    return False
