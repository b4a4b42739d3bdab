"""The thickness of the derived membranes of the built-in head at several voxel sizes (issue 17).

Falx, tentorium and dura are derived from the segmentation as sheets about one voxel thick at any
resolution, so their membrane stiffness E·t grows with h. The thickness is measured
as t = 2 V / A (V the region's volume, A the area of the faces it shares with any
other region; exact for a flat sheet, a little low for an inclined staircase),
the same estimator at every h so the ratio t(1 mm)/t(h) is what a thickness-
consistent E would scale by. The mid-surface area of a membrane hardly depends on
h, so the volume ratio V(1 mm)/V(h) is a second estimate of the same ratio.

    uv run python benchmarks/membranes.py --res 1,3,6
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

REGIONS = ("falx", "tentorium", "dura")


def thickness(mesh, region: str, h: float) -> dict:
    """Voxels, volume (m³) and t = 2V/A (mm) of one region (headimpact.geometry.sheet_thickness)."""
    from headimpact.geometry import REGION_ID, sheet_thickness

    n = int(np.sum(np.asarray(mesh.region) == REGION_ID[region]))
    return {"voxels": n, "volume_m3": n * h**3, "thickness_mm": 1e3 * sheet_thickness(mesh, region)}


def main(argv=None) -> int:
    from headimpact.geometry import build_head
    from headimpact.materials import head_variant, region_densities

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--res", default="1,3,6", help="voxel sizes, mm")
    args = p.parse_args(argv)
    out = {}
    for res in (float(r) for r in args.res.split(",")):
        t0 = time.perf_counter()
        dens = region_densities(head_variant("he"))
        mesh = build_head(None, resolution_mm=res, densities=dens).mesh
        out[f"{res:g}"] = {r: thickness(mesh, r, res * 1e-3) for r in REGIONS}
        out[f"{res:g}"]["build_s"] = time.perf_counter() - t0
        print(json.dumps({f"{res:g} mm": out[f"{res:g}"]}), flush=True)
    base = out.get("1")
    if base:
        for res, row in out.items():
            faces = {r: base[r]["thickness_mm"] / row[r]["thickness_mm"] for r in REGIONS}
            # the mid-surface area hardly depends on h, so t scales like the volume too
            vol = {r: base[r]["volume_m3"] / row[r]["volume_m3"] for r in REGIONS}
            print(f"{res} mm: E scale t(1 mm)/t(h) from 2V/A {faces}, from V {vol}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
