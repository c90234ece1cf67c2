"""``wingman demo``: the simulated fleet, end to end."""
