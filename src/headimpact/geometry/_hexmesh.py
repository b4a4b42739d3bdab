"""The hexahedral mesh handed from the head-model builder to the solver."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from headimpact.errors import InputError
from headimpact.regions import BRAIN_BULK, REGION_ID, REGION_NAME

__all__ = ["HexMesh", "HEX_FACES", "face_pairs"]

# The six faces of a VTK hexahedron, each ordered so that its right-hand normal points out.
HEX_FACES = np.array(
    [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
)


def face_pairs(elements: np.ndarray):
    """Every face two hexahedra share.

    Returns
    -------
    (faces, owner, i, j)
        ``faces`` (6 n_el, 4): every element's faces, as that element orders them;
        ``owner`` (6 n_el,): the element of each; ``i``, ``j``: the two rows of
        ``faces`` that are one shared face.
    """
    faces = elements[:, HEX_FACES].reshape(-1, 4)
    owner = np.repeat(np.arange(len(elements)), 6)
    keys = np.sort(faces, axis=1)
    order = np.lexsort(keys.T[::-1])
    same = np.all(keys[order][1:] == keys[order][:-1], axis=1)
    return faces, owner, order[:-1][same], order[1:][same]


@dataclass(frozen=True)
class HexMesh:
    """An 8-node hexahedral mesh with one region id per element.

    Coordinates are in metres in the SAE J211 head frame (x anterior, y right,
    z inferior) with the origin at the head's centre of mass, unless a user
    builds a mesh by hand in another frame.

    Attributes
    ----------
    nodes : ndarray, shape (n_nodes, 3), float64
        Reference node coordinates in m.
    elements : ndarray, shape (n_elements, 8), int32
        Node indices per element in VTK_HEXAHEDRON / Abaqus C3D8 order
        (face 0-1-2-3, then 4-5-6-7 opposite it), with positive volume.
    region : ndarray, shape (n_elements,), int32
        Region id per element (see :data:`headimpact.geometry.REGIONS`).
    skull_nodes : ndarray, shape (n_nodes,), bool
        True for nodes that move with the rigid skull (every node of a skull
        element).
    voxel_size : float or None
        Edge length in m when every element is the same axis-aligned cube
        (voxel mesh), else None.
    cell_data : dict[str, ndarray]
        Extra per-element attributes (e.g. ``"hemisphere"``, ``"gyral_sulcal"``,
        ``"label"`` = source segmentation label).
    image_to_head : ndarray, shape (4, 4)
        Affine from image voxel indices to head-frame coordinates in m.
    """

    nodes: np.ndarray
    elements: np.ndarray
    region: np.ndarray
    skull_nodes: np.ndarray
    voxel_size: float | None = None
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    image_to_head: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        n, e = len(self.nodes), len(self.elements)
        if self.nodes.ndim != 2 or self.nodes.shape[1] != 3:
            raise InputError(f"nodes must have shape (n, 3), got {self.nodes.shape}")
        if self.elements.ndim != 2 or self.elements.shape[1] != 8:
            raise InputError(f"elements must have shape (e, 8), got {self.elements.shape}")
        if self.region.shape != (e,):
            raise InputError(f"region must have shape ({e},), got {self.region.shape}")
        if self.skull_nodes.shape != (n,):
            raise InputError(f"skull_nodes must have shape ({n},), got {self.skull_nodes.shape}")
        if e and (self.elements.min() < 0 or self.elements.max() >= n):
            raise InputError("element connectivity refers to nodes that do not exist")
        if not np.all(np.isfinite(self.nodes)):
            raise InputError("node coordinates contain NaN or Inf")

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.nodes)

    @property
    def n_elements(self) -> int:
        """Number of elements."""
        return len(self.elements)

    def region_names(self) -> np.ndarray:
        """Region name per element, shape (n_elements,)."""
        return np.array([REGION_NAME[int(i)] for i in self.region])

    def mask(self, *names: str) -> np.ndarray:
        """Boolean element mask of the named regions."""
        ids = [REGION_ID[n] for n in names]
        return np.isin(self.region, ids)

    def brain_mask(self) -> np.ndarray:
        """Boolean element mask of the brain-bulk set 𝓑 (SPEC §5)."""
        return self.mask(*BRAIN_BULK)
