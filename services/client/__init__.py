"""Command-line clients of the REST API: ``wingman formation``, ``status``, ``land``, ..."""
