"""The study's head model in memory (:class:`Head`) and as the file ``out/head.npz``.

Planning builds the head once per study (or reads a matching file back);
execution saves it before the first run, and every run of the study (in this
process, in a local worker or on a remote Dask worker that shares the output
directory) loads the same ``head.npz`` instead of rebuilding the head from the
segmentation. The file is a checkpoint-style
archive (atomic, SHA-256 of its arrays) whose header names the ``[head]``
section and the package version it was built with; a changed head section
rebuilds it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from headimpact.errors import CheckpointError
from headimpact.study._archive import load_checkpoint, save_checkpoint

__all__ = ["HEAD_FILE", "Head", "read_head", "save_head", "load_head", "mesh_digest", "mesh_kind"]

#: The cached head, relative to the study's output directory.
HEAD_FILE = "head.npz"

#: Heads loaded by this process, by (path, mesh digest): a worker that runs several
#: runs of one study reads its head once.
_LOADED: dict[tuple[str, str], object] = {}


def mesh_digest(mesh) -> str:
    """SHA-256 of a mesh's topology, voxel grid and region labels.

    A checkpoint is only resumed on the mesh it was computed on: a changed head
    build (e.g. a geometry fix that relabels a few voxels) keeps the element
    count, so the count alone cannot tell. Integers only, so the digest does not
    depend on the platform's floating-point rounding.
    """
    h = hashlib.sha256()
    arrays = [mesh.elements, mesh.region, mesh.cell_data.get("ijk", np.zeros(0))]
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a, dtype=np.int64))
        h.update(str(a.shape).encode() + a.tobytes())
    size = mesh.voxel_size
    h.update(repr(None if size is None else round(float(size), 12)).encode())
    scale = mesh.cell_data.get("layer_scale")
    if scale is not None:  # a layer at its anatomical thickness: same topology, another model
        h.update(b"layer_scale" + np.round(np.asarray(scale, float), 9).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Head:
    """The mesh and what the analysis needs from the head model.

    Attributes
    ----------
    mesh : HexMesh
    pairs : ndarray (n_pairs, 2) int
        Gyral and sulcal element index per pair (may be empty).
    info : dict
        Source, resolution, region counts.
    """

    mesh: Any
    pairs: np.ndarray
    info: dict


def _json_info(info: dict) -> dict:
    return {k: v for k, v in info.items() if isinstance(v, str | int | float | dict)}


def read_head(path: Path, expect: dict) -> tuple[str, Head] | None:
    """(mesh digest, head) of the head file at ``path`` if its header matches ``expect``."""
    if not Path(path).exists():
        return None
    try:
        header, _ = load_checkpoint(path, expect)
    except CheckpointError:
        return None  # another head section or version: rebuilt (checkpoints name their mesh)
    return header["mesh_sha256"], load_head(path, header["mesh_sha256"])


def save_head(path: Path, head: Head, digest: str, expect: dict) -> None:
    """Write ``head`` to ``path`` (atomic) with ``expect`` (what built it) in its header."""
    m = head.mesh
    arrays = {
        "nodes": m.nodes,
        "elements": m.elements,
        "region": m.region,
        "skull_nodes": m.skull_nodes,
        "image_to_head": m.image_to_head,
        "pairs": np.asarray(head.pairs, np.int64),
        **{f"cell_data/{k}": v for k, v in m.cell_data.items()},
    }
    header = {**expect, "mesh_sha256": digest, "voxel_size": m.voxel_size,
              "info": _json_info(head.info)}  # fmt: skip
    save_checkpoint(path, header, arrays)
    _LOADED.clear()
    _LOADED[(str(path), digest)] = head


def load_head(path: str | Path, digest: str):
    """The head saved by :func:`cached_head` (once per process), checked against ``digest``."""
    from headimpact.geometry import HexMesh

    key = (str(path), digest)
    if key not in _LOADED:
        header, a = load_checkpoint(Path(path), {"mesh_sha256": digest})
        mesh = HexMesh(
            nodes=a["nodes"],
            elements=a["elements"],
            region=a["region"],
            skull_nodes=a["skull_nodes"],
            voxel_size=header["voxel_size"],
            cell_data={k[10:]: v for k, v in a.items() if k.startswith("cell_data/")},
            image_to_head=a["image_to_head"],
        )
        _LOADED.clear()  # one study's head at a time
        _LOADED[key] = Head(mesh, a["pairs"], header["info"])
    return _LOADED[key]


def mesh_kind(head: dict) -> str:
    """The convergence table's name of the mesh a ``[head]`` table builds.

    "voxels" or "resolved" (``csf_layer_rows`` > 0), then "-anatomical" (its thinned rows
    at the full layer's compliance), "-faired" (the layer between faired surfaces), "-tc"
    (thickness-consistent membranes) and "-smooth" (faired interfaces), in that order:
    the names of ``benchmarks/convergence.py --mesh`` and of the shipped error table.
    Keys absent take the defaults they had before they existed.
    """
    rows = int(head.get("csf_layer_rows", 0))
    kind = "resolved" if rows else "voxels"
    if rows and head.get("csf_layer_thickness", "extruded") == "anatomical":
        kind += "-anatomical"
    if rows and head.get("csf_layer_shape", "offset") == "faired":
        kind += "-faired"
    if head.get("membrane_stiffness", "as-meshed") == "thickness-consistent":
        kind += "-tc"
    if head.get("smooth_interfaces", False):
        kind += "-smooth"
    return kind
