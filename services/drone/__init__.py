"""``wingman drone``: set up and inspect real AR.Drones (station mode, info)."""
