"""Wingman's processes: one package per role (``services.<role>``)."""
