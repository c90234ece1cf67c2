"""``wingman sim``: simulated AR.Drones speaking the real protocol over UDP, in one arena."""
