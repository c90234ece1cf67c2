"""``wingman api``: the REST API of the fleet (FastAPI)."""
