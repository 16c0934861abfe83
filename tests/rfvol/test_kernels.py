"""The warm-up compiles every kernel variant a build, a plan, a move and a snapshot use."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

from conftest import MESHES

_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numba
    from rfvol import Planner, bottleneck, grid, heap, implicit_graph, lattice, load_scene, render, search
    from rfvol import block_choice, convex_walk, costs, far_field, fold, joined, kept_fold, sparse, topology, triangle_tree, voxel_walk, zones
    from rfvol.kernels import warm_up

    modules = (
        search, bottleneck, heap, implicit_graph, lattice, render, grid,
        block_choice, convex_walk, costs, far_field, fold, joined, kept_fold, sparse, topology, triangle_tree, voxel_walk, zones,
    )

    def compiled():
        return {
            f"{m.__name__}.{name}": len(k.signatures)
            for m in modules
            for name, k in vars(m).items()
            if isinstance(k, numba.core.registry.CPUDispatcher)
        }

    warm_up()
    before = compiled()
    planner = Planner(load_scene(sys.argv[1]))
    for mode in ("zone", "skeleton", "shortest"):
        for radius in (0.0, 0.1):
            planner.plan([1, 1, 1], [9, 5, 3], via=[[2.5, 5, 2]], radius=radius, mode=mode)
    planner.plan([1, 1, 1], [9, 5, 3], suboptimality=0.5)
    torus = planner.scene.obstacle("torus")
    moved = torus.moved([[0, 0, 1, 7.0], [0, 1, 0, 2], [-1, 0, 0, 2], [0, 0, 0, 1]])
    scene = planner.scene.with_obstacles([o for o in planner.scene.obstacles if o.id != "torus"] + [moved])
    for band in (None, 4.0):
        Planner(scene, previous=planner, band=band).plan([1, 1, 1], [9, 5, 3])
    render.render_scene(planner.scene, path=[[1, 1, 1], [9, 5, 3]], start=[1, 1, 1], goal=[9, 5, 3], via=[[2.5, 5, 2]], width=64, height=48)
    after = compiled()
    print(json.dumps({k: after[k] - before.get(k, 0) for k in after if after[k] != before.get(k, 0)}))
    """
)


def test_nothing_is_compiled_after_the_warm_up() -> None:
    done = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(MESHES / "demo.json")],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {}
