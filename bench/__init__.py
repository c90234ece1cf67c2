"""Wingman's benchmarks. ``make bench`` (``python -m bench``) runs them all and
writes their results, with the command and the machine, to docs/benchmarks.md.

Each benchmark is a module ``bench/<name>.py`` with ``main() -> str`` that runs
it and returns a markdown section; ``python -m bench.<name>`` runs one alone.
"""
