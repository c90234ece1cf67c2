"""Benchmarks and offline tuning rigs (``make bench`` runs them)."""
