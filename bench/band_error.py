"""What the band costs in accuracy: ``F_alpha`` and its zone against the build exact at every voxel.

Run from the repository root: ``.venv/bin/python bench/band_error.py [--shape 100 100 30] [--obstacles 40]
[--alpha 0.9 0.6] [--other-folds]``.

On scale_up's room of N boxes and spheres (``bench/scale_up.py``), it builds the fields exact at
every voxel (``band=None``, the paper's ``F_alpha``) and with each band configuration: the band
alone (exact throughout it), and the band with its smooth tier from ``exact_band`` out
(docs/design.md §1.12). For each it prints the exact values kept per voxel, the smooth ones, the
largest error of ``F_alpha`` as a share of the clearance (over every voxel, and over free space
alone), and the share of the exact zone's voxels (``−ΔF·F ≥ τ``, τ = 0.5) that the banded zone
gains or loses, at each α. The build's ``F_alpha`` folds the kept terms and carries the stood-in
ones through their sums (``rfvol/far_field.py``).

``--other-folds`` adds, for each configuration, two other ways with the stood-in terms: folding
their box distances with the kept terms at every voxel (what the build did before the sums; it
makes ``F_alpha`` depend on every obstacle everywhere), and leaving them out (an obstacle beyond
its band counts as infinitely far, ``r_and(a, ∞) = a``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from scale_up import scene_spec  # noqa: E402

from rfvol.field import SceneFields  # noqa: E402
from rfvol.fold import sorted_fold  # noqa: E402
from rfvol.grid import Grid  # noqa: E402
from rfvol.lattice import BLOCK  # noqa: E402
from rfvol.rfunctions import r_and  # noqa: E402
from rfvol.scene_file import scene_from_dict  # noqa: E402
from rfvol.zones import medial_zone  # noqa: E402


def _kept(fields: SceneFields, oid: str) -> np.ndarray:
    """Grid-shaped: the voxels of obstacle ``oid``'s exact and smooth blocks (where its own value is folded)."""
    field, shape = fields.fields[oid], fields.grid.shape
    blocks = np.zeros(tuple(-(-n // BLOCK) for n in shape), dtype=bool)
    for rows in (field.blocks, field.smooth):
        if len(rows):
            blocks[tuple(rows.T)] = True
    voxels = blocks.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)
    return voxels[: shape[0], : shape[1], : shape[2]]


def _stand_ins_folded(fields: SceneFields, alpha: float) -> np.ndarray:
    """``F_alpha`` folding at each voxel the boundary and every obstacle's term, its box distance where it is stood in."""
    stack = np.stack([fields.boundary.reshape(-1)] + [fields.distances[oid].reshape(-1) for oid in fields.ids])
    return sorted_fold(stack, alpha=alpha).reshape(fields.grid.shape)


def _dropped_fold(fields: SceneFields, alpha: float) -> tuple[np.ndarray, float]:
    """``F_alpha`` folding at each voxel only the boundary and the terms kept there, and the mean count of those."""
    # Strategy: a stood-in term is +inf; sorted, the finite ones come first, and each fold step
    # applies only where its term is finite (r_and(a, inf) = a, which the formula itself cannot give)
    terms = [fields.boundary.astype(np.float64)]
    for oid in fields.ids:
        terms.append(np.where(_kept(fields, oid), fields.fields[oid].window().astype(np.float64), np.inf))
    stack = np.sort(np.stack(terms) + 0.0, axis=0)
    out = stack[0]
    for term in stack[1:]:
        finite = np.isfinite(term)
        out = np.where(finite, r_and(out, np.where(finite, term, 0.0), alpha=alpha), out)
    return out, float(np.isfinite(stack).sum(axis=0).mean())


CONFIGURATIONS = [(4.0, None), (4.0, 2.0), (4.0, 1.5), (2.0, None), (1.5, None)]
"""(band, exact_band): exact_band None keeps the band exact throughout."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", nargs=3, type=int, default=[100, 100, 30], metavar=("NX", "NY", "NZ"))
    parser.add_argument("--obstacles", type=int, default=40)
    parser.add_argument("--alpha", nargs="+", type=float, default=[0.9, 0.6])
    parser.add_argument(
        "--other-folds", action="store_true", help="also fold the stood-in box distances, and leave them out"
    )
    args = parser.parse_args()
    spec = scene_spec(str(args.obstacles), tuple(args.shape))
    scene = scene_from_dict(spec)
    grid = Grid.from_bounds(spec["bounds"], pitch=spec["pitch"])
    exact = SceneFields(grid, scene.obstacles, band=None)
    clearance = np.maximum(np.abs(exact.clearance.astype(np.float64)), grid.pitch)
    truth = {alpha: exact.combined(alpha=alpha) for alpha in args.alpha}
    zones = {alpha: medial_zone(field, pitch=grid.pitch, tau=0.5) for alpha, field in truth.items()}
    print(f"{args.obstacles} obstacles on {grid.shape[0]} x {grid.shape[1]} x {grid.shape[2]} = {grid.size} voxels")
    print(
        "| band | exact_band | stood-in terms | terms folded per voxel | exact per voxel | smooth per voxel | "
        + " | ".join(f"α = {a}: max F error / c | in free space | zone voxels changed" for a in args.alpha)
        + " |"
    )
    print("|---" * (6 + 3 * len(args.alpha)) + "|")
    free = exact.clearance > 0
    for band, exact_band in CONFIGURATIONS:
        fields = SceneFields(grid, scene.obstacles, band=band, exact_band=exact_band)
        kept = sum(len(f.blocks) for f in fields.fields.values()) * 64 / grid.size
        smooth = sum(len(f.smooth) for f in fields.fields.values()) * 64 / grid.size
        shown = "—" if exact_band is None else f"{exact_band:g}"
        folds = ["sums", "box distances folded", "left out"] if args.other_folds else ["sums"]
        for fold in folds:
            cells = []
            kept_count = _dropped_fold(fields, 1.0)[1]
            count = 1.0 + len(fields.ids) if fold == "box distances folded" else kept_count
            for alpha in args.alpha:
                if fold == "sums":
                    field = fields.combined(alpha=alpha).astype(np.float64)
                elif fold == "box distances folded":
                    field = _stand_ins_folded(fields, alpha).astype(np.float64)
                else:
                    field = _dropped_fold(fields, alpha)[0]
                share = np.abs(field - truth[alpha]) / clearance
                zone = medial_zone(field.astype(np.float32), pitch=grid.pitch, tau=0.5)
                changed = int((zone ^ zones[alpha]).sum()) / max(1, int(zones[alpha].sum()))
                cells += [f"{100 * share.max():.2f}%", f"{100 * share[free].max():.2f}%", f"{100 * changed:.2f}%"]
            print(
                f"| {band:g} | {shown} | {fold} | {count:.2f} | {kept:.2f} | {smooth:.2f} | " + " | ".join(cells) + " |"
            )


if __name__ == "__main__":
    main()
