"""``wingman natnet``: a fleet's bodies, scripted, served as an OptiTrack NatNet server."""
