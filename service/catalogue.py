"""The meshes scenes may name: bundled files and uploads, parsed on threads of their own and cached.

A scene's ``mesh`` names an uploaded mesh by id or a bundled file (under
``meshes_dir``) by name. :class:`MeshCatalogue` resolves those names, keeps
parsed meshes within ``mesh_cache_bytes`` and the facts a listing shows of each
bundled file (:class:`MeshFacts`, counted once per version of the file), and
checks an upload from its cheapest facts first: the header's face count before
the file is read whole, the parsed mesh before anything is stored. Parsing and
scene validation run on two threads of their own (:meth:`MeshCatalogue.check`),
so uploads never wait behind long plans.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, TypeVar

import trimesh

from rfvol.errors import MeshError, SceneFileError
from rfvol.mesh_io import MESH_FORMATS, load_mesh
from rfvol.mesh_size import least_triangles
from service.caches import ByteCache
from service.config import Settings
from service.problems import LimitExceeded
from service.records import MeshRecord
from service.schemas import json_safe
from service.store import Store

__all__ = ["MeshCatalogue", "MeshFacts", "mesh_facts", "mesh_refs", "unknown_mesh"]

T = TypeVar("T")
_FACTS_CACHE_BYTES = 4 * 2**20
"""Budget of the facts of bundled files: a few hundred bytes an entry."""


@dataclass(frozen=True)
class MeshFacts:
    """What a listing shows of a mesh that loads."""

    triangles: int
    bounds: list[list[float]]
    watertight: bool
    """A closed surface, consistently wound."""


def mesh_facts(mesh: trimesh.Trimesh) -> MeshFacts:
    """The facts of a parsed mesh: triangle count, bounds, and whether it is a consistently wound closed surface."""
    return MeshFacts(
        triangles=len(mesh.faces),
        bounds=json_safe(mesh.bounds),
        watertight=bool(mesh.is_watertight and mesh.is_winding_consistent),
    )


def _mesh_bytes(mesh: trimesh.Trimesh) -> int:
    return int(mesh.vertices.nbytes + mesh.faces.nbytes)


class MeshCatalogue:
    """Bundled and uploaded meshes, with their caches and the parsing threads.

    Parameters
    ----------
    settings : Settings
        ``meshes_dir``, ``mesh_cache_bytes`` and ``max_triangles``.
    store : Store
        Where uploads are kept.
    """

    def __init__(self, settings: Settings, store: Store) -> None:
        self.settings = settings
        self.store = store
        self.meshes: ByteCache[tuple[str, float], trimesh.Trimesh] = ByteCache(settings.mesh_cache_bytes, _mesh_bytes)
        """Parsed meshes by reference and the bundled file's time stamp (0 for an upload)."""
        self.facts: ByteCache[tuple[Path, float], MeshFacts | str] = ByteCache(_FACTS_CACHE_BYTES)
        """The facts of bundled files (or why one does not load) by path and time stamp."""
        self._checks = ThreadPoolExecutor(max_workers=2, thread_name_prefix="rfvol-check")

    def close(self) -> None:
        """Wait for the parsing threads to stop."""
        self._checks.shutdown(wait=True, cancel_futures=True)

    def check(self, work: Callable[[], T]) -> T:
        """Run parsing or validation ``work`` on the catalogue's threads and wait for it (call from a worker thread)."""
        return self._checks.submit(work).result()

    # --------------------------------------------------------------- bundled
    def bundled_meshes(self) -> list[Path]:
        """Mesh files in the bundled directory, by name."""
        folder = self.settings.meshes_dir
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower().lstrip(".") in MESH_FORMATS)

    def bundled_mesh(self, name: str) -> Path | None:
        """The bundled file of this name, or None."""
        return next((path for path in self.bundled_meshes() if path.name == name), None)

    def bundled_facts(self, path: Path) -> MeshFacts | str:
        """A bundled file's facts (cached by its time stamp), or why it does not load."""
        try:
            key = (path, path.stat().st_mtime)
        except OSError as exc:  # removed while listed
            return f"the file cannot be read: {exc.strerror}"
        cached = self.facts.get(key)
        if cached is not None:
            return cached
        facts: MeshFacts | str
        try:
            facts = mesh_facts(self.check(lambda: load_mesh(path, name=path.name)))
        except MeshError as exc:
            facts = exc.message
        self.facts.put(key, facts)
        return facts

    # --------------------------------------------------------------- uploads
    def add_upload(self, file: BinaryIO, *, filename: str, file_type: str | None, name: str | None) -> MeshRecord:
        """Check an uploaded file, cheapest facts first, and store it.

        Parameters
        ----------
        file : binary file
            The upload, at its start.
        filename : str
            The client's file name ('' when none); its extension names the format unless ``file_type`` does.
        file_type : str, optional
            One of :data:`rfvol.mesh_io.MESH_FORMATS` (any case).
        name : str, optional
            The name to show (default the file name).

        Raises
        ------
        MeshError
            An unknown format, an empty file, or one that does not parse into a usable mesh.
        LimitExceeded
            More than ``max_triangles`` triangles (from the header when it says).
        """
        kind = (file_type or Path(filename).suffix.lstrip(".")).lower()
        if kind not in MESH_FORMATS:
            raise MeshError(
                f"mesh format {kind!r} is not one of {list(MESH_FORMATS)}; name the file with its extension or give file_type",
                parameter="file_type",
                value=kind,
            )
        limit = self.settings.max_triangles
        # the cheapest facts first: the header's (or a streamed) face count before the file is read whole
        least = self.check(lambda: least_triangles(file, kind))
        if least > limit:
            raise LimitExceeded(
                f"the mesh has at least {least} triangles (from its {kind} header or face records), over the limit of {limit}",
                extra={"parameter": "file", "limit": limit},
            )
        data = file.read()
        if not data:
            raise MeshError("the uploaded file is empty", parameter="file", value=filename)
        facts = mesh_facts(self.check(lambda: load_mesh(data, file_type=kind, name=filename or "upload")))
        if facts.triangles > limit:
            raise LimitExceeded(
                f"the mesh has {facts.triangles} triangles, over the limit of {limit}",
                extra={"parameter": "file", "limit": limit},
            )
        return self.store.add_mesh(
            name=name or filename or "upload",
            file_type=kind,
            data=data,
            triangles=facts.triangles,
            bounds=facts.bounds,
            watertight=facts.watertight,
        )

    # ------------------------------------------------------------ references
    def resolve_mesh(self, ref: str) -> trimesh.Trimesh:
        """A scene's ``mesh`` reference: an uploaded mesh id, else a bundled file name (a copy, cached).

        Raises
        ------
        SceneFileError
            When ``ref`` names neither (:func:`unknown_mesh`).
        MeshError
            When the file does not load.
        """
        bundled = {p.name: p for p in self.bundled_meshes()}
        key = (ref, bundled[ref].stat().st_mtime if ref in bundled else 0.0)
        cached = self.meshes.get(key)
        if cached is not None:
            return cached.copy()
        stored = self.store.mesh_data(ref)
        if stored is not None:
            mesh = load_mesh(stored[0], file_type=stored[1], name=ref)
        elif ref in bundled:
            mesh = load_mesh(bundled[ref], name=ref)
        else:
            raise unknown_mesh(ref)
        self.meshes.put(key, mesh)
        return mesh.copy()

    def missing_meshes(self, spec: dict[str, Any]) -> list[str]:
        """The mesh references of ``spec`` that name neither an uploaded nor a bundled mesh (reads no mesh)."""
        bundled = {p.name for p in self.bundled_meshes()}
        return [ref for ref in mesh_refs(spec) if ref not in bundled and self.store.mesh(ref) is None]

    def known_triangles(self, ref: str) -> int:
        """An uploaded mesh's stored triangle count (0 for a bundled or unknown one: counted once read)."""
        record = self.store.mesh(ref)
        return record.triangles if record is not None else 0


def mesh_refs(spec: dict[str, Any]) -> list[str]:
    """The ``mesh`` references of a scene spec's obstacles, in order (a spec not yet validated may hold anything)."""
    obstacles = spec.get("obstacles", [])
    if not isinstance(obstacles, list):
        return []
    return [o["mesh"] for o in obstacles if isinstance(o, dict) and isinstance(o.get("mesh"), str)]


def unknown_mesh(ref: str) -> SceneFileError:
    """The error of a scene naming a mesh that is neither uploaded nor bundled."""
    return SceneFileError(
        f"mesh {ref!r} is neither an uploaded mesh id nor a bundled mesh; GET /meshes lists them",
        parameter="mesh",
        value=ref,
    )
