"""``/meshes``: the bundled meshes and uploads (multipart, validated with trimesh, stored)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response

from rfvol.mesh_io import MESH_FORMATS
from service.bodies import JsonRoute
from service.deps import CatalogueDep, StoreDep
from service.problems import NotFound, error_responses
from service.schemas import PRINTABLE, MeshOut
from service.views import bundled_mesh, json_response, mesh_list, uploaded_mesh

__all__ = ["router"]

router = APIRouter(prefix="/meshes", tags=["meshes"], route_class=JsonRoute)


@router.get("", response_model=list[MeshOut], summary="Bundled meshes, then uploaded ones")
def list_meshes(store: StoreDep, catalogue: CatalogueDep) -> list[MeshOut]:
    return mesh_list(catalogue, store)


@router.get(
    "/{mesh_id}",
    response_model=MeshOut,
    responses=error_responses(404, 422),
    summary="One mesh, bundled (by file name) or uploaded (by id)",
)
def get_mesh(
    mesh_id: Annotated[str, PathParam(max_length=200, pattern=PRINTABLE)], store: StoreDep, catalogue: CatalogueDep
) -> MeshOut:
    record = store.mesh(mesh_id)
    if record is not None:
        return uploaded_mesh(record)
    path = catalogue.bundled_mesh(mesh_id)
    if path is None:
        raise NotFound(f"no mesh {mesh_id!r}; GET /meshes lists them", extra={"mesh_id": mesh_id})
    return bundled_mesh(path, catalogue.bundled_facts(path))


@router.post(
    "",
    status_code=201,
    response_model=MeshOut,
    responses=error_responses(400, 413, 422),
    summary="Upload a mesh file (STL, OBJ, PLY, OFF, GLB, GLTF, DAE)",
)
def upload_mesh(
    file: Annotated[UploadFile, File(description="The mesh file")],
    catalogue: CatalogueDep,
    file_type: Annotated[
        str | None,
        Form(
            description="Format, if the file name does not say (lower or upper case)",
            json_schema_extra={"enum": list(MESH_FORMATS)},
        ),
    ] = None,
    name: Annotated[
        str | None, Form(max_length=200, pattern=PRINTABLE, description="A name to show (default the file name)")
    ] = None,
) -> Response:
    record = catalogue.add_upload(file.file, filename=file.filename or "", file_type=file_type, name=name)
    return json_response(uploaded_mesh(record), status_code=201, headers={"Location": f"/meshes/{record.id}"})
