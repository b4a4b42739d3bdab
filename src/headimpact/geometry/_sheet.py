r"""The thickness of a sheet-like region (falx, tentorium) of a voxel mesh.

A membrane derived from a segmentation is a sheet about one voxel thick at any
voxel size, so its membrane stiffness E·t grows with h. Its thickness is

.. math:: t = \frac{2V}{A}

with V the region's volume and A the area of its voxels' faces that no other voxel
of the region shares: exact for a flat sheet (both sides count), a little low for
an inclined staircase, whose steps add area. The same estimator at every h makes
the ratio t(1 mm)/t(h) the factor of a thickness-consistent E. The built-in head's
falx measures 0.93 / 2.79 / 4.61 mm at 1 / 3 / 6 mm, its tentorium 0.84 / 2.47 /
3.98 mm (``benchmarks/membranes.py``; ``benchmarks/NOTES.md``).
"""

from __future__ import annotations

import numpy as np

from headimpact.errors import InputError
from headimpact.geometry._hexmesh import HexMesh
from headimpact.regions import region_id

__all__ = ["sheet_thickness", "paper_membrane_thickness"]


def sheet_thickness(mesh: HexMesh, region: str) -> float:
    """Thickness t = 2V/A (m) of ``region``'s voxels (module docstring).

    Needs the voxel index ``cell_data["ijk"]`` of the region's elements (voxel
    meshes and the kept voxels of a resolved CSF layer have it) and a voxel size.
    """
    rid = region_id(region)
    mine = np.flatnonzero(np.asarray(mesh.region) == rid)
    if mine.size == 0:
        raise InputError(f"the mesh has no {region} element: no thickness to measure")
    ijk = mesh.cell_data.get("ijk") if mesh.cell_data else None
    if ijk is None:
        raise InputError(f"the mesh has no voxel index (cell_data['ijk']): {region}'s sheet "
                         "thickness is measured on voxel meshes")  # fmt: skip
    cells = np.asarray(ijk)[mine] + 1
    grid = np.zeros(cells.max(axis=0) + 2, dtype=bool)
    grid[tuple(cells.T)] = True
    exposed = sum(int(np.sum(grid & ~np.roll(grid, s, axis=a))) for a in range(3) for s in (1, -1))
    corner = mesh.nodes[mesh.elements[mine]]
    volume = float(np.sum(np.abs(np.linalg.det(corner[:, [1, 3, 4]] - corner[:, [0]]))))
    h = np.cbrt(volume / mine.size)
    return 2.0 * volume / (exposed * h * h)


def paper_membrane_thickness() -> dict[str, float]:
    """Region → thickness (m) of the derived membranes in the paper's 1 mm mesh (package data)."""
    import tomllib
    from importlib.resources import files

    data = tomllib.loads(files("headimpact.geometry").joinpath("data/membranes.toml").read_text())
    out = {}
    for region, row in data.items():
        t = row["thickness_1mm"]
        if t["unit"] != "mm":
            raise InputError(f"membranes.toml: {region}.thickness_1mm must be in mm")
        out[region] = float(t["value"]) * 1e-3
    return out
