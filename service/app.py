"""The application factory: ``create_app(settings)``.

Nothing is created at import time. The app opens the store, the mesh
catalogue and the registry when it starts (queueing again builds a previous
run left unfinished) and cancels builds and closes them when it stops.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import ExitStack, asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware

import rfvol
from rfvol.block_jobs import dask_client
from rfvol.kernels import warm_up
from service.catalogue import MeshCatalogue
from service.config import Settings
from service.deps import require_api_key
from service.gate import KeyGate
from service.limits import BodyLimit
from service.problems import error_responses, install_problem_handlers
from service.registry import Registry
from service.routes import drawing, health, inspect, meshes, obstacles, plans, scenes, viewer
from service.store import open_store

__all__ = ["create_app"]

_DESCRIPTION = """Collision-free paths that keep their distance from triangle-mesh obstacles:
R-function fields over a voxel grid, medial zones, A* through ordered via sites,
live obstacle changes. Errors are RFC 9457 problem details (`GET /problems`)."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the rfvol service.

    Parameters
    ----------
    settings : Settings, optional
        Defaults to ``Settings()``, read from the ``RFVOL_*`` environment.
    """
    settings = settings if settings is not None else Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        with ExitStack() as cluster:  # the Dask client, closed however the start or the run ends
            client = None
            if (
                settings.dask_scheduler is not None
            ):  # first: an unreachable scheduler stops the start, naming its setting
                opened = dask_client(settings.dask_scheduler, parameter="RFVOL_DASK_SCHEDULER")
                client = await asyncio.to_thread(cluster.enter_context, opened)
            store = await asyncio.to_thread(
                open_store,
                settings.database,
                plans_kept=settings.plans_kept,
                pool_size=settings.database_pool,
                timeout=settings.database_timeout,
            )  # an unreachable database stops the start, naming RFVOL_DATABASE
            cluster.callback(store.close)  # after the registry and the catalogue, before the Dask client
            catalogue = MeshCatalogue(settings, store)
            registry = Registry(settings, store, catalogue, executor=client)
            app.state.store, app.state.catalogue, app.state.registry = store, catalogue, registry
            try:
                await asyncio.to_thread(registry.resume)  # parses stored specs: not on the event loop
                await asyncio.to_thread(
                    warm_up
                )  # the first build and plan wait neither for numba nor for open3d's import
                yield
            finally:
                registry.close()
                catalogue.close()  # the store closes after them (its callback above)

    app = FastAPI(title="rfvol", version=rfvol.__version__, description=_DESCRIPTION, lifespan=lifespan)
    app.state.settings = settings
    install_problem_handlers(app)
    app.include_router(health.router)
    app.include_router(viewer.router)
    viewer.mount_assets(app)
    secured = [Depends(require_api_key)]
    for module in (meshes, scenes, obstacles, plans, inspect, drawing):
        app.include_router(module.router, dependencies=secured, responses=error_responses(401, 422))
    app.add_middleware(BodyLimit, max_bytes=settings.max_json_bytes, max_upload_bytes=settings.max_upload_bytes)
    if settings.api_key is not None:  # outside the body limit: a request without the key learns no limit
        app.add_middleware(KeyGate, api_key=settings.api_key)
    _link_scene_operations(app)
    if settings.cors_origins:  # outermost: a preflight carries no key
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Content-Type", "X-API-Key"],
            expose_headers=["Location", "Retry-After"],
        )
    return app


def _link_scene_operations(app: FastAPI) -> None:
    """OpenAPI links from a created scene to every operation on it, so that clients and fuzzers can follow them."""
    plain = app.openapi

    def with_links() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = plain()
        links = {}
        for path, operations in schema["paths"].items():
            if path.startswith("/scenes/{scene_id}") and "{obstacle_id}" not in path and "{plan_id}" not in path:
                for method, operation in operations.items():
                    links[operation["operationId"]] = {
                        "operationId": operation["operationId"],
                        "parameters": {"scene_id": "$response.body#/id"},
                        "description": f"{method.upper()} {path} on the scene just created",
                    }
        created = schema["paths"]["/scenes"]["post"]["responses"]
        for status in ("201", "202"):
            created[status]["links"] = links
        return schema

    app.openapi = with_links  # type: ignore[method-assign]
