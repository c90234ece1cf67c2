"""Benchmarks: ``python -m bench`` runs each ``bench/<name>.py``; results in docs/benchmarks.md."""
