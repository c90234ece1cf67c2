"""Wingman's common library: what two or more processes use.

Import names follow the folders: ``shared.geometry`` is ``shared/geometry.py``,
``services.gateway`` is ``services/gateway/``.
"""
