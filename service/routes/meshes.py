"""``/meshes``: the bundled meshes and uploads (multipart, validated with trimesh, stored)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, File, Form, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse

from rfvol.errors import MeshError
from rfvol.mesh_io import MESH_FORMATS, load_mesh
from rfvol.mesh_size import least_triangles
from service.bodies import JsonRoute
from service.deps import RegistryDep, SettingsDep, StoreDep
from service.problems import LimitExceeded, NotFound, error_responses
from service.registry import Registry
from service.schemas import MeshOut
from service.store import MeshRecord

router = APIRouter(prefix="/meshes", tags=["meshes"], route_class=JsonRoute)

def _bundled(path: Path, registry: Registry) -> MeshOut:
    """A bundled file's facts (cached by its time stamp); a file that does not load is listed with the reason."""
    try:
        key = ("bundled mesh", path, path.stat().st_mtime)
    except OSError as exc:  # removed while listed
        return _unreadable(path, f"the file cannot be read: {exc.strerror}")
    cached: MeshOut | None = registry.info_cache.get(key)
    if cached is not None:
        return cached
    try:
        mesh = registry.check(lambda: load_mesh(path, name=path.name))
    except MeshError as exc:
        info = _unreadable(path, exc.message)
    else:
        info = MeshOut(
            id=path.name,
            kind="bundled",
            name=path.name,
            file_type=path.suffix.lower().lstrip("."),
            triangles=len(mesh.faces),
            bounds=mesh.bounds.tolist(),
            watertight=bool(mesh.is_watertight and mesh.is_winding_consistent),
            readable=True,
            error=None,
        )
    registry.info_cache.put(key, info)
    return info


def _unreadable(path: Path, reason: str) -> MeshOut:
    return MeshOut(
        id=path.name,
        kind="bundled",
        name=path.name,
        file_type=path.suffix.lower().lstrip("."),
        triangles=None,
        bounds=None,
        watertight=None,
        readable=False,
        error=reason,
    )


def _uploaded(record: MeshRecord) -> MeshOut:
    return MeshOut(
        id=record.id,
        kind="uploaded",
        name=record.name,
        file_type=record.file_type,
        triangles=record.triangles,
        bounds=record.bounds,
        watertight=record.watertight,
        readable=True,
        error=None,
    )


@router.get("", response_model=list[MeshOut], summary="Bundled meshes, then uploaded ones")
def list_meshes(store: StoreDep, registry: RegistryDep) -> list[MeshOut]:
    return [_bundled(p, registry) for p in registry.bundled_meshes()] + [_uploaded(m) for m in store.meshes()]


@router.get("/{mesh_id}", response_model=MeshOut, responses=error_responses(404, 422), summary="One mesh, bundled (by file name) or uploaded (by id)")
def get_mesh(mesh_id: Annotated[str, PathParam(max_length=200)], store: StoreDep, registry: RegistryDep) -> MeshOut:
    record = store.mesh(mesh_id)
    if record is not None:
        return _uploaded(record)
    for path in registry.bundled_meshes():
        if path.name == mesh_id:
            return _bundled(path, registry)
    raise NotFound(f"no mesh {mesh_id!r}; GET /meshes lists them", extra={"mesh_id": mesh_id})


@router.post("", status_code=201, response_model=MeshOut, responses=error_responses(400, 413, 422), summary="Upload a mesh file (STL, OBJ, PLY, OFF, GLB, GLTF, DAE)")
def upload_mesh(
    file: Annotated[UploadFile, File(description="The mesh file")],
    store: StoreDep,
    registry: RegistryDep,
    settings: SettingsDep,
    file_type: Annotated[
        str | None,
        Form(description="Format, if the file name does not say (lower or upper case)", json_schema_extra={"enum": list(MESH_FORMATS)}),
    ] = None,
    name: Annotated[str | None, Form(max_length=200, description="A name to show (default the file name)")] = None,
) -> JSONResponse:
    filename = file.filename or ""
    kind = (file_type or Path(filename).suffix.lstrip(".")).lower()
    if kind not in MESH_FORMATS:
        raise MeshError(
            f"mesh format {kind!r} is not one of {list(MESH_FORMATS)}; name the file with its extension or give file_type",
            parameter="file_type",
            value=kind,
        )
    # the cheapest facts first: the header's (or a streamed) face count before the file is read whole
    least = registry.check(lambda: least_triangles(file.file, kind))
    if least > settings.max_triangles:
        raise LimitExceeded(
            f"the mesh has at least {least} triangles (from its {kind} header or face records), over the limit of {settings.max_triangles}",
            extra={"parameter": "file", "limit": settings.max_triangles},
        )
    data = file.file.read()
    if not data:
        raise MeshError("the uploaded file is empty", parameter="file", value=filename)
    mesh = registry.check(lambda: load_mesh(data, file_type=kind, name=filename or "upload"))
    if len(mesh.faces) > settings.max_triangles:
        raise LimitExceeded(
            f"the mesh has {len(mesh.faces)} triangles, over the limit of {settings.max_triangles}",
            extra={"parameter": "file", "limit": settings.max_triangles},
        )
    record = store.add_mesh(
        name=name or filename or "upload",
        file_type=kind,
        data=data,
        triangles=len(mesh.faces),
        bounds=mesh.bounds.tolist(),
        watertight=bool(mesh.is_watertight and mesh.is_winding_consistent),
    )
    return JSONResponse(_uploaded(record).model_dump(), status_code=201, headers={"Location": f"/meshes/{record.id}"})
