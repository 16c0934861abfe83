"""Compile every numba kernel now (or load it from numba's disk cache), not on first use.

The service calls :func:`warm_up` at start-up and the Docker image
:func:`compile_kernels` at build time, so no request waits for the compiler: the distance
queries of a scene build (:mod:`rfvol.lattice` through :mod:`rfvol.triangle_tree`, and :mod:`rfvol.convex_walk`'s planes for convex meshes) and the choice of the blocks they are asked at (:mod:`rfvol.block_choice`) and the scatter of their blocks (:mod:`rfvol.sparse`), the fold of ``F_alpha`` (:mod:`rfvol.fold`) and the gather of its kept terms and the sums of its far ones (:mod:`rfvol.kept_fold`, :mod:`rfvol.far_field`), the search (:mod:`rfvol.search`) with its cost factors (:mod:`rfvol.costs`) and the
bottleneck tree (:mod:`rfvol.bottleneck`) and the search of whether a leg's ends are joined (:mod:`rfvol.joined`) with the heap and neighbour steps they share
(:mod:`rfvol.heap`, :mod:`rfvol.implicit_graph`), the grid's bounds of the clearance for segment
checks (:mod:`rfvol.grid`), the walk of a segment's voxels (:mod:`rfvol.voxel_walk`), the medial zone's mask (:mod:`rfvol.zones`), the
thinning of the topology-safe zones (:mod:`rfvol.topology`) and the snapshot renderer (:mod:`rfvol.render`).
"""

from __future__ import annotations

import numpy as np

from rfvol import (
    block_choice,
    bottleneck,
    costs,
    far_field,
    fold,
    grid,
    joined,
    kept_fold,
    lattice,
    render,
    search,
    sparse,
    topology,
    triangle_tree,
    voxel_walk,
    zones,
)
from rfvol.distance import open3d_module
from rfvol.scene import Obstacle, Scene

__all__ = ["compile_kernels", "warm_up"]


def compile_kernels() -> None:
    """Run each kernel once on a tiny input."""
    search.compile_kernels()
    bottleneck.compile_kernels()
    costs.compile_kernels()
    joined.compile_kernels()
    lattice.compile_kernel()
    block_choice.compile_kernels()
    triangle_tree.compile_kernels()
    sparse.compile_kernels()
    fold.compile_kernels()
    far_field.compile_kernels()
    kept_fold.compile_kernels()
    grid.compile_kernel()
    voxel_walk.compile_kernels()
    topology.compile_kernels()
    zones.compile_kernels()
    triangle = Obstacle(id="t", vertices=np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), faces=np.array([[0, 1, 2]]))
    scene = Scene(bounds=np.array([[-1.0, -1, -1], [2, 2, 2]]), obstacles=(triangle,))
    render.render_scene(scene, path=[[0, 0, 1], [1, 1, 1]], start=[0, 0, 1], width=16, height=16)


def warm_up() -> None:
    """:func:`compile_kernels`, and import open3d (about a second and 100 MB), so the first build waits for neither."""
    compile_kernels()
    open3d_module()
