"""``wingman record``: every key of the fleet into an MCAP file."""
