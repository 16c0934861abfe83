"""Service fixtures (the helpers they use live in service_helpers.py)."""

from __future__ import annotations

from service_helpers import client, database, postgres_server, settings, slot_scene

__all__ = ["client", "database", "postgres_server", "settings", "slot_scene"]
