"""Service fixtures (the helpers they use live in service_helpers.py)."""

from __future__ import annotations

from service_helpers import client, settings, slot_scene

__all__ = ["client", "settings", "slot_scene"]
