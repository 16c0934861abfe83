"""Request dependencies: the app's settings, store, mesh catalogue and registry; the API key; scene lookup."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, Path, Request

from service.catalogue import MeshCatalogue
from service.config import Settings
from service.gate import key_matches, key_problem
from service.problems import NotFound
from service.records import SceneRecord
from service.registry import Registry
from service.schemas import PRINTABLE
from service.store import Store

__all__ = ["CatalogueDep", "RegistryDep", "SceneDep", "SettingsDep", "StoreDep", "require_api_key"]


def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def _store(request: Request) -> Store:
    store: Store = request.app.state.store
    return store


def _catalogue(request: Request) -> MeshCatalogue:
    catalogue: MeshCatalogue = request.app.state.catalogue
    return catalogue


def _registry(request: Request) -> Registry:
    registry: Registry = request.app.state.registry
    return registry


SettingsDep = Annotated[Settings, Depends(_settings)]
StoreDep = Annotated[Store, Depends(_store)]
CatalogueDep = Annotated[MeshCatalogue, Depends(_catalogue)]
RegistryDep = Annotated[Registry, Depends(_registry)]


def require_api_key(
    settings: SettingsDep,
    x_api_key: Annotated[str | None, Header(description="Needed when the service sets RFVOL_API_KEY")] = None,
) -> None:
    """Refuse the request unless ``X-API-Key`` matches the configured key (when one is set)."""
    if settings.api_key is None:
        return
    if not key_matches(x_api_key, settings.api_key):  # service.gate refused it already, before the body
        raise key_problem(x_api_key)


def _scene(store: StoreDep, scene_id: Annotated[str, Path(max_length=100, pattern=PRINTABLE)]) -> SceneRecord:
    record = store.scene(scene_id)
    if record is None:
        raise NotFound(f"no scene {scene_id!r}; GET /scenes lists them", extra={"scene_id": scene_id})
    return record


SceneDep = Annotated[SceneRecord, Depends(_scene)]
