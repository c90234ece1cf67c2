"""``wingman gateway --drone ID``: the one process that talks to a drone (AT out, navdata in)."""
