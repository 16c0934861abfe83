"""A mesh file's triangle count from its header, or a streaming count, before it is parsed.

Parsing a mesh costs far more than its file: a 62 MB OBJ of 7.8M faces takes
tens of seconds and gigabytes in trimesh. :func:`least_triangles` reads only
what a format says of its size — STL's face count, PLY's ``element face``,
OFF's counts, the accessors of the glTF meshes a node draws, the ``count``
attributes of the COLLADA geometries a node draws — or, for OBJ and ASCII STL,
counts face records in fixed-size chunks. The answer is a lower bound on the
faces the parser reads from the file (a polygon of n corners is n − 2
triangles; a mesh drawn by several nodes counts once), so a file it puts over
the triangle limit is over it. The limit counts the file's faces as read,
degenerate ones included: they cost the parse as much as the others, though
:func:`rfvol.mesh_io.clean_mesh` drops them afterwards.
"""

from __future__ import annotations

import json
import re
import struct
from typing import IO, Any

__all__ = ["least_triangles"]

_CHUNK = 1 << 20
"""Bytes read at a time by the streaming counts."""

_DAE_EVENTS = re.compile(
    rb"<!--.*?-->"  # a comment: skipped
    rb"|<geometry\b[^>]*?\bid\s*=\s*[\"']([^\"']+)[\"']"  # 1: a geometry opens
    rb"|<(?:triangles|polylist|polygons)\b[^>]*?\bcount\s*=\s*[\"'](\d+)[\"']"  # 2: its primitives' count
    rb"|<instance_geometry\b[^>]*?\burl\s*=\s*[\"']#([^\"']+)[\"']",  # 3: a node draws a geometry
    re.DOTALL,
)
_PLY_FACES = re.compile(rb"^element\s+face\s+(\d+)\s*$", re.MULTILINE)
_GLB_MAGIC = b"glTF"
_GLTF_TRIANGLES = 4
"""glTF primitive mode of a triangle list (the default)."""


def least_triangles(stream: IO[bytes], file_type: str) -> int:
    """A lower bound on the triangles of a mesh file, read without parsing it.

    Parameters
    ----------
    stream : binary file object
        Positioned anywhere; read from its start and left at its start.
    file_type : str
        One of :data:`rfvol.mesh_io.MESH_FORMATS`.

    Returns
    -------
    int
        At most the number of triangles the parsed mesh has; 0 when the header
        says nothing (the parser then decides).
    """
    stream.seek(0)
    try:
        counter = _COUNTERS.get(file_type.lower().lstrip("."))
        return counter(stream) if counter is not None else 0
    finally:
        stream.seek(0)


def _stl(stream: IO[bytes]) -> int:
    head = stream.read(84)
    stream.seek(0, 2)
    size = stream.tell()
    if len(head) == 84:
        (declared,) = struct.unpack("<I", head[80:84])
        if size == 84 + 50 * declared:  # binary STL: the header's count is the file's
            return int(declared)
    stream.seek(0)
    return _count_token(stream, b"endfacet")


def _obj(stream: IO[bytes]) -> int:
    # Strategy: a face record is a line starting "f "; count "\nf " across chunks, carrying
    # each chunk's last two bytes (too few to hold a whole marker, enough that a marker cut
    # at the chunk's end is seen in the next). trimesh reads no "f\t" line as a face, so
    # neither does this count: it stays a lower bound.
    count, tail = 0, b"\n"
    while chunk := stream.read(_CHUNK):
        text = tail + chunk
        count += text.count(b"\nf ")
        tail = text[-2:]
    return count


def _count_token(stream: IO[bytes], token: bytes) -> int:
    count, tail = 0, b""
    keep = len(token) - 1
    while chunk := stream.read(_CHUNK):
        text = tail + chunk
        count += text.count(token)
        tail = text[-keep:] if keep else b""  # too short to hold a token: none is counted twice
    return count


def _ply(stream: IO[bytes]) -> int:
    head = stream.read(64 * 1024)
    end = head.find(b"end_header")
    if end < 0:
        return 0
    found = _PLY_FACES.search(head[:end].replace(b"\r\n", b"\n"))
    return int(found.group(1)) if found else 0


def _off(stream: IO[bytes]) -> int:
    words: list[bytes] = []
    for line in stream.read(64 * 1024).splitlines():
        line = line.split(b"#", 1)[0].strip()
        if line:
            words.extend(line.split())
        if len(words) >= 4:
            break
    if len(words) < 3 or not words[0].upper().endswith(b"OFF"):
        return 0
    try:  # "OFF", then the vertex, face and edge counts
        return max(int(words[2]), 0)
    except ValueError:
        return 0


def _glb(stream: IO[bytes]) -> int:
    head = stream.read(20)
    if len(head) < 20 or head[:4] != _GLB_MAGIC:
        return 0
    length, kind = struct.unpack("<I4s", head[12:20])
    if kind != b"JSON" or length > 64 * 2**20:
        return 0
    return _gltf_triangles(stream.read(length))


def _gltf(stream: IO[bytes]) -> int:
    return _gltf_triangles(stream.read())


def _gltf_triangles(text: bytes) -> int:
    try:
        document = json.loads(text)
        accessors: list[dict[str, Any]] = document.get("accessors", [])
        meshes: list[dict[str, Any]] = document.get("meshes", [])
        nodes: list[dict[str, Any]] = document.get("nodes", [])
        scenes: list[dict[str, Any]] = document.get("scenes", [])
        # only the meshes the scene's nodes draw are loaded: walk the node tree from the scene's roots
        roots = scenes[document.get("scene", 0)].get("nodes", []) if scenes else range(len(nodes))
        drawn, stack, seen = set(), list(roots), set()
        while stack:
            node = stack.pop()
            if not isinstance(node, int) or not 0 <= node < len(nodes) or node in seen:
                continue
            seen.add(node)
            if isinstance(nodes[node].get("mesh"), int):
                drawn.add(nodes[node]["mesh"])
            stack.extend(nodes[node].get("children", []))
        total = 0
        for mesh in (meshes[m] for m in sorted(drawn) if 0 <= m < len(meshes)):
            for primitive in mesh.get("primitives", []):
                if primitive.get("mode", _GLTF_TRIANGLES) != _GLTF_TRIANGLES:
                    continue
                index = primitive.get("indices", primitive.get("attributes", {}).get("POSITION"))
                if isinstance(index, int) and 0 <= index < len(accessors):
                    total += int(accessors[index].get("count", 0)) // 3
        return total
    except (ValueError, TypeError, AttributeError, IndexError, KeyError):
        return 0  # not the JSON glTF promises: the parser says why


def _dae(stream: IO[bytes]) -> int:
    # Strategy: one pass over the events that matter — a geometry opening, its primitives'
    # count attributes, a node drawing a geometry — skipping comments, chunk by chunk. What is
    # left after a chunk's last event is carried to the next (all of it inside an unclosed
    # comment, else the last 512 bytes, long enough for a tag cut at the chunk's end). Only the
    # geometries some node draws are counted, once each: trimesh loads no other.
    counts: dict[bytes, int] = {}
    drawn: set[bytes] = set()
    current: bytes | None = None
    tail = b""
    while chunk := stream.read(_CHUNK):
        text = tail + chunk
        last = 0
        for found in _DAE_EVENTS.finditer(text):
            last = found.end()
            geometry, count, draws = found.groups()
            if geometry is not None:
                current = geometry
            elif count is not None and current is not None:
                counts[current] = counts.get(current, 0) + int(count)
            elif draws is not None:
                drawn.add(draws)
        rest = text[last:]
        comment = rest.find(b"<!--")
        tail = rest[comment:] if comment >= 0 else rest[-512:]
    return sum(counts.get(g, 0) for g in drawn)


_COUNTERS = {"stl": _stl, "obj": _obj, "ply": _ply, "off": _off, "glb": _glb, "gltf": _gltf, "dae": _dae}
