"""Topology of voxel sets: Betti numbers, and thinning that keeps the homotopy type.

A set of voxels is taken as the union of their closed cubes, so voxels that share
a face, an edge or a corner touch (26-connectivity) and the background, outside the
grid included, is 6-connected — the pair under which digital topology matches the
cubes' (Kong and Rosenfeld). Then:

* ``β0`` is the number of 26-components; ``β2`` the number of cavities, background
  6-components that do not reach past the grid; the Euler characteristic
  ``χ = V − E + F − C`` counts the cubes' vertices, edges, faces and cubes; and
  ``β1 = β0 + β2 − χ`` the independent loops.
* A voxel is *simple* when removing it changes no component, loop or cavity:
  its 26-neighbours in the set form one 26-component, and the background among its
  18-neighbours has one 6-component 6-adjacent to it (Bertrand and Malandain's local
  test). :func:`thin` removes simple voxels, lowest priority first, and never a
  protected one, so the set it returns has the homotopy type of the set it was given
  and holds every protected voxel.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["betti", "compile_kernels", "curve_skeleton", "euler_characteristic", "thin"]


def euler_characteristic(mask: NDArray[np.bool_]) -> int:
    """``χ`` of the union of the closed unit cubes of the voxels in ``mask`` (3-D bool)."""
    # Strategy: a vertex, edge or face of the lattice belongs to the union when any voxel
    # around it does: 8, 4 or 2 voxels, each a shift of the padded mask; OR them and count.
    p = np.pad(np.asarray(mask, dtype=bool), 1)
    inner = slice(1, -1)
    lo, hi = slice(None, -1), slice(1, None)
    cubes = int(mask.sum())
    faces = sum(
        int(
            (
                p[tuple(lo if a == b else inner for b in range(3))]
                | p[tuple(hi if a == b else inner for b in range(3))]
            ).sum()
        )
        for a in range(3)
    )
    edges = 0
    for a in range(3):  # edges along axis a: the 4 voxels around them in the other two axes
        around = np.zeros(tuple(p.shape[b] - 2 if b == a else p.shape[b] - 1 for b in range(3)), dtype=bool)
        for s in (lo, hi):
            for t in (lo, hi):
                others = iter((s, t))
                around |= p[tuple(inner if b == a else next(others) for b in range(3))]
        edges += int(around.sum())
    vertices = np.zeros(tuple(n - 1 for n in p.shape), dtype=bool)
    for x in (lo, hi):
        for y in (lo, hi):
            for z in (lo, hi):
                vertices |= p[x, y, z]
    return int(vertices.sum()) - edges + faces - cubes


def betti(mask: NDArray[np.bool_]) -> tuple[int, int, int]:
    """``(β0, β1, β2)`` of the voxels of ``mask`` (26-connected; the background, outside the grid too, 6-connected)."""
    mask = np.asarray(mask, dtype=bool)
    b0 = int(ndimage.label(mask, structure=np.ones((3, 3, 3), dtype=bool))[1])
    background = np.pad(~mask, 1, constant_values=True)  # one component holds the outside
    b2 = int(ndimage.label(background, structure=ndimage.generate_binary_structure(3, 1))[1]) - 1
    return b0, b0 + b2 - euler_characteristic(mask), b2


def thin(mask: NDArray[np.bool_], protected: NDArray[np.bool_], priority: NDArray[np.floating]) -> NDArray[np.bool_]:
    """Remove simple voxels of ``mask``, lowest ``priority`` first, until none but protected ones are left.

    Parameters
    ----------
    mask : (nx, ny, nz) bool ndarray
    protected : (nx, ny, nz) bool ndarray
        Voxels never removed.
    priority : (nx, ny, nz) float ndarray
        The order of removal (ties: C order).

    Returns
    -------
    (nx, ny, nz) bool ndarray
        A subset of ``mask`` holding ``mask & protected``, of the same homotopy type.
    """
    keep = np.ascontiguousarray(mask, dtype=np.bool_).copy()
    guard = np.ascontiguousarray(protected, dtype=np.bool_)
    candidates = np.flatnonzero(keep & ~guard)
    order = candidates[np.argsort(np.asarray(priority).reshape(-1)[candidates], kind="stable")]
    rank = np.full(keep.size, -1, dtype=np.int64)
    rank[order] = np.arange(len(order))
    _thin(keep, guard.reshape(-1), order, rank)
    return keep


def curve_skeleton(
    mask: NDArray[np.bool_], protected: NDArray[np.bool_], priority: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """A curve skeleton of ``mask``: :func:`thin`, with every cavity's closed sheet punctured and thinned away.

    :func:`thin` keeps a closed sheet round each cavity (an obstacle that floats in
    the free space); removing one voxel of the sheet next to the cavity joins the
    cavity to the outside and turns the sheet into a disk, which thins down to a
    curve. A puncture changes ``β2`` only, so the skeleton has the components and
    the independent loops of ``mask`` and no cavity.

    Parameters
    ----------
    mask, protected : (nx, ny, nz) bool ndarray
    priority : (nx, ny, nz) float ndarray
        The order of removal; each puncture takes the sheet's lowest-priority voxel beside its cavity.

    Returns
    -------
    (nx, ny, nz) bool ndarray
        A subset of ``mask`` holding ``mask & protected``, with ``β0``, ``β1`` of ``mask`` and ``β2 = 0``.
    """
    six = ndimage.generate_binary_structure(3, 1)
    values = np.asarray(priority)
    guard = np.asarray(protected, dtype=bool)
    skeleton = thin(mask, guard, values)
    sealed: set[tuple[int, int, int]] = set()  # a voxel of each cavity whose sheet is all protected: left as it is
    while True:
        # one puncture per labelling: two cavities beside one wall, both punctured at once, would open a loop
        labels, count = ndimage.label(np.pad(~skeleton, 1, constant_values=True), structure=six)
        outside = labels[0, 0, 0]
        labels = labels[1:-1, 1:-1, 1:-1]
        cavities = [c for c in range(1, count + 1) if c != outside]
        cavity = next((c for c in cavities if not any(labels[v] == c for v in sealed)), None)
        if cavity is None:
            return skeleton
        inside = labels == cavity
        beside = np.argwhere(ndimage.binary_dilation(inside, structure=six) & skeleton & ~guard)
        if len(beside) == 0:
            sealed.add(tuple(int(i) for i in np.argwhere(inside)[0]))  # type: ignore[arg-type]
            continue
        skeleton[tuple(beside[np.argmin(values[tuple(beside.T)])])] = False
        skeleton = thin(skeleton, guard, values)


@numba.njit(cache=True, nogil=True)
def _components(cells, adjacency):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Labels (−1 where ``cells`` is False) of the components of the 27 cells under ``adjacency`` (27, 27) and their count."""
    label = np.full(27, -1, dtype=np.int64)
    stack = np.empty(27, dtype=np.int64)
    count = 0
    for seed in range(27):
        if not cells[seed] or label[seed] >= 0:
            continue
        label[seed] = count
        top = 0
        stack[0] = seed
        while top >= 0:
            c = stack[top]
            top -= 1
            for d in range(27):
                if adjacency[c, d] and cells[d] and label[d] < 0:
                    label[d] = count
                    top += 1
                    stack[top] = d
        count += 1
    return label, count


def _adjacency() -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Over the 27 cells of a 3 × 3 × 3 cube (C order, 13 the centre): 26- and 6-adjacency, the 18-neighbours, the faces."""
    offsets = np.indices((3, 3, 3)).reshape(3, -1).T - 1
    gap = np.abs(offsets[:, None, :] - offsets[None, :, :])
    touch = gap.max(axis=2) == 1
    face = touch & (gap.sum(axis=2) == 1)
    away = np.abs(offsets).sum(axis=1)
    return touch, face, (away >= 1) & (away <= 2), away == 1


_TOUCH, _FACE, _N18, _SIX = _adjacency()


@numba.njit(cache=True, nogil=True)
def _is_simple(keep, i, j, k, touch, face, n18, six):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Whether voxel (i, j, k) of ``keep`` is simple (the (26, 6) test on its 3 × 3 × 3 neighbourhood)."""
    nx, ny, nz = keep.shape
    inside = np.zeros(27, dtype=np.bool_)
    for a in range(3):
        for b in range(3):
            for c in range(3):
                x, y, z = i + a - 1, j + b - 1, k + c - 1
                if 0 <= x < nx and 0 <= y < ny and 0 <= z < nz:
                    inside[9 * a + 3 * b + c] = keep[x, y, z]
    inside[13] = False
    _, count = _components(inside, touch)
    if count != 1:
        return False
    background = np.zeros(27, dtype=np.bool_)
    for n in range(27):
        background[n] = n18[n] and not inside[n]
    label, _ = _components(background, face)
    seen = -1
    for n in range(27):
        if six[n] and background[n]:
            if seen < 0:
                seen = label[n]
            elif label[n] != seen:
                return False
    return seen >= 0


@numba.njit(cache=True, nogil=True)
def _thin(keep, protected, order, rank):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Ordered passes: each removes the simple voxels among its candidates, in rank order; the next looks again at the neighbours of those removed."""
    nx, ny, nz = keep.shape
    flat = keep.reshape(-1)
    queued = np.zeros(flat.size, dtype=np.bool_)
    todo = order.copy()
    while len(todo):
        removed = np.empty(len(todo), dtype=np.int64)
        gone = 0
        for m in range(len(todo)):
            v = todo[m]
            queued[v] = False
            if not flat[v]:
                continue
            i, rest = v // (ny * nz), v % (ny * nz)
            j, k = rest // nz, rest % nz
            if _is_simple(keep, i, j, k, _TOUCH, _FACE, _N18, _SIX):
                flat[v] = False
                removed[gone] = v
                gone += 1
        # the neighbours of what went may have become simple: look at them again, in rank order
        again = np.empty(26 * gone, dtype=np.int64)
        count = 0
        for m in range(gone):
            v = removed[m]
            i, rest = v // (ny * nz), v % (ny * nz)
            j, k = rest // nz, rest % nz
            for a in range(-1, 2):
                for b in range(-1, 2):
                    for c in range(-1, 2):
                        x, y, z = i + a, j + b, k + c
                        if 0 <= x < nx and 0 <= y < ny and 0 <= z < nz:
                            u = (x * ny + y) * nz + z
                            if flat[u] and not protected[u] and not queued[u]:
                                queued[u] = True
                                again[count] = u
                                count += 1
        todo = again[:count][np.argsort(rank[again[:count]])]


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) the thinning kernel."""
    thin(np.ones((3, 3, 3), dtype=bool), np.zeros((3, 3, 3), dtype=bool), np.zeros((3, 3, 3)))
