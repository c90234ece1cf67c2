"""``wingman replay``: a recording back onto its keys, with its original timing."""
