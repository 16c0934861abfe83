"""A mesh file's triangle count from its header, or a streaming count, before it is parsed.

Parsing a mesh costs far more than its file: a 62 MB OBJ of 7.8M faces takes
tens of seconds and gigabytes in trimesh. :func:`least_triangles` reads only
what a format says of its size — STL's face count, PLY's ``element face``,
OFF's counts, glTF's accessors, COLLADA's ``count`` attributes — or, for OBJ
and ASCII STL, counts face records in fixed-size chunks. The answer is a lower
bound on the triangles :func:`rfvol.mesh_io.load_mesh` would give (a polygon of
n corners is n − 2 triangles; a glTF mesh drawn by several nodes counts once),
so a file it puts over a limit is over that limit.
"""

from __future__ import annotations

import json
import re
import struct
from typing import IO, Any

__all__ = ["least_triangles"]

_CHUNK = 1 << 20
"""Bytes read at a time by the streaming counts."""

_DAE_COUNT = re.compile(rb"<(?:triangles|polylist|polygons)\b[^>]*?\bcount\s*=\s*[\"'](\d+)[\"']")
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
        total = 0
        for mesh in document.get("meshes", []):
            for primitive in mesh.get("primitives", []):
                if primitive.get("mode", _GLTF_TRIANGLES) != _GLTF_TRIANGLES:
                    continue
                index = primitive.get("indices", primitive.get("attributes", {}).get("POSITION"))
                if isinstance(index, int) and 0 <= index < len(accessors):
                    total += int(accessors[index].get("count", 0)) // 3
        return total
    except (ValueError, TypeError, AttributeError):
        return 0  # not the JSON glTF promises: the parser says why


def _dae(stream: IO[bytes]) -> int:
    # Strategy: sum the count attributes of the primitive elements, chunk by chunk, with an
    # overlap long enough to hold one opening tag cut at a chunk's end.
    total, tail = 0, b""
    while chunk := stream.read(_CHUNK):
        text = tail + chunk
        last = 0
        for found in _DAE_COUNT.finditer(text):
            total += int(found.group(1))
            last = found.end()
        tail = text[max(last, len(text) - 512) :]
    return total


_COUNTERS = {"stl": _stl, "obj": _obj, "ply": _ply, "off": _off, "glb": _glb, "gltf": _gltf, "dae": _dae}
