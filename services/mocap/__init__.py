"""``wingman mocap``: motion-capture ingestion (``services.mocap.main``)."""
