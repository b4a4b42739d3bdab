"""Preprocessing: a HexMesh plus materials → the arrays the time loop reads.

Elements are reordered so that each material group is one contiguous slice;
rigid (skull) elements are dropped from the element arrays. On a mesh where only
part of the elements are the voxel cube (a resolved CSF layer, smoothed
interfaces) the cubes come first, as the uniform gradient block, and the others
after them (:mod:`headimpact.solver._blocks`); a group is then one material in one
block. Nodal sums use a
node-centric gather (each node reads its ≤ K incident element-corner forces)
rather than a scatter, which is the fastest layout in JAX on CPU and GPU (SPEC §7).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from headimpact.errors import InputError
from headimpact.geometry import BRAIN_BULK, REGION_ID, REGION_NAME, HexMesh
from headimpact.materials import DISSIPATION_KINDS, tension_share
from headimpact.solver._blocks import BlockedElement, Blocks
from headimpact.solver.elements import Element, Reference, reference_geometry

__all__ = ["Arrays", "Group", "Model", "build_model"]


@dataclass(frozen=True)
class Group:
    """A contiguous slice ``[start, stop)`` of the sorted elements sharing one material.

    On a mesh in two gradient blocks a material has one group in each block it
    occurs in (``block`` 0: the uniform cubes, 1: the rest; always 0 otherwise).

    Its integration points are the slices ``[q n + start, q n + stop)`` of the
    point axis (q < ``n_points``), so the material state of the group has
    ``n_points · (stop − start)`` points, point-major.
    """

    material: Any
    start: int
    stop: int
    regions: tuple[str, ...]
    block: int = 0

    @property
    def dissipation(self) -> str:
        """The energy-balance bucket of the group's material (its ``dissipation``)."""
        return self.material.dissipation


class Arrays(NamedTuple):
    """Device arrays of a model (component-major: node arrays are ``(3, n_nodes)``)."""

    conn: Any  # (8, n_el) int32 node ids per corner
    # (8, 3) uniform mesh or (8, 3, n_el), 1/m: the uniform (element-mean) gradient;
    # Blocks((8, 3), (8, 3, n_rest)) on a mesh in two gradient blocks
    B: Any
    element: Any  # the element formulation's constants (Element.prepare), per block if split
    volume: Any  # (n_el,) m³
    lame: Any  # (2, n_el) λ, μ of the material tangent at F = I, Pa (stable step)
    # (n_el,) share of the P-wave modulus that stiffens in tension (materials.tension_share)
    tension: Any
    rho_c: Any  # (n_el, 2): density, wave speed (bulk viscosity)
    # (6, n_el) 1/m²: xx, yy, zz, xy, xz, yz of M = Σ_a B_a ⊗ B_a (the bulk viscosity's
    # current length, _kernel.bulk_viscous_length)
    metric: Any
    # (K, n_nodes) int32 flat indices a * 3 n_el + e into (8, 3, n_el) forces, pad 24 n_el
    incidence: Any
    mass: Any  # (n_nodes,) lumped mass kg (≥ tiny, so 1/m is finite)
    free: Any  # (3, n_nodes) 1 where the dof is integrated, 0 where fixed/driven
    X: Any  # (3, n_nodes) reference coordinates relative to the rotation centre, m
    brain: Any  # (n_el,) bool brain-bulk elements
    # (n_el,) stiffness factor s of each element's material (its density is ρ/s): a
    # resolved layer's shortened rows at their anatomical thickness; None: all 1
    scale: Any = None


@dataclass(frozen=True)
class Model:
    """Host-side description of a mesh prepared for the solver."""

    arrays: Arrays
    groups: tuple[Group, ...]
    order: np.ndarray  # sorted element k is original element order[k]
    n_elements_total: int
    region: np.ndarray  # region id per sorted element
    n_uniform: int  # elements on the uniform path (the first ones): all, some (blocks) or 0
    skull_nodes: np.ndarray
    center: np.ndarray
    characteristic_length: np.ndarray  # per sorted element, m
    element: Element  # the formulation the step runs (a BlockedElement on a split mesh)
    element_mass: np.ndarray  # per sorted element, kg (m_e / 8 of it at each corner node)

    @property
    def uniform(self) -> bool:
        """One uniform gradient B for every element (a voxel mesh)."""
        return self.n_uniform == len(self.order)

    @property
    def split(self) -> bool:
        """True where the elements are in two gradient blocks (see :mod:`~._blocks`)."""
        return 0 < self.n_uniform < len(self.order)


def _is_rigid(material: Any) -> bool:
    return material is None or bool(material.rigid)


def _check_dissipation(material: Any, region: str) -> None:
    kind = getattr(material, "dissipation", None)
    if kind not in DISSIPATION_KINDS:
        raise InputError(
            f"material {type(material).__name__} of region {region!r} has dissipation = "
            f"{kind!r}; a Material names where its dissipated energy goes: one of "
            f"{', '.join(DISSIPATION_KINDS)} (see headimpact.materials.Material)"
        )


def _material_of(materials: Mapping, rid: int) -> Any:
    name = REGION_NAME.get(rid, str(rid))
    for key in (name, rid):
        if key in materials:
            return materials[key]
    if name == "skull":
        return None
    raise InputError(
        f"no material given for region {name!r} (id {rid}); pass materials={{{name!r}: ...}}"
    )


def _incidence(conn: np.ndarray, n_nodes: int) -> np.ndarray:
    """Node-centric table (K, n_nodes) of flat corner indices a * 3 n_el + e (pad 24 n_el)."""
    n_el = conn.shape[1]
    flat = np.arange(8)[:, None] * (3 * n_el) + np.arange(n_el)[None, :]
    node = conn.ravel()
    idx = np.argsort(node, kind="stable")
    counts = np.bincount(node, minlength=n_nodes)
    K = max(int(counts.max()), 1)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(node)) - np.repeat(start, counts)
    table = np.full((K, n_nodes), 24 * n_el, dtype=np.int32)
    table[slot, node[idx]] = flat.ravel()[idx]
    return table


def _sort_by_material(region: np.ndarray, materials: Mapping):
    """Deformable materials, the sorted element order and each sorted element's material.

    Materials in order of first appearance by region id; in the sorted order each
    material is one contiguous slice and rigid elements are dropped.
    """
    mats, group_of_region = [], {}
    for rid in np.unique(region):
        mat = _material_of(materials, int(rid))
        if _is_rigid(mat):
            continue
        _check_dissipation(mat, REGION_NAME.get(int(rid), str(rid)))
        if mat not in mats:
            mats.append(mat)
        group_of_region[int(rid)] = mats.index(mat)
    if not mats:
        raise InputError("the mesh has no deformable element")
    gid = np.array([group_of_region.get(int(r), -1) for r in region])
    keep = np.flatnonzero(gid >= 0)
    order = keep[np.argsort(gid[keep], kind="stable")]
    return mats, order, gid[order]


def _groups(mats: list, gid_sorted: np.ndarray, region_sorted: np.ndarray,
            n_uniform: int) -> tuple[Group, ...]:  # fmt: skip
    """One group per run of one material within one block (from ``n_uniform`` on: block 1)."""
    block = (np.arange(len(gid_sorted)) >= n_uniform).astype(int)
    cut = np.flatnonzero((np.diff(gid_sorted) != 0) | (np.diff(block) != 0)) + 1
    groups = []
    for a, b in zip(np.r_[0, cut], np.r_[cut, len(gid_sorted)], strict=True):
        regs = tuple(REGION_NAME.get(int(r), str(r)) for r in np.unique(region_sorted[a:b]))
        groups.append(Group(mats[gid_sorted[a]], int(a), int(b), regs, int(block[a])))
    return tuple(groups)


def _cube_mask(Bf: np.ndarray) -> np.ndarray:
    """Elements whose uniform gradient is the mesh's most common one (its voxel cube), (n_el,).

    Equal to the tolerance of the uniform-mesh test (1e-9 of the largest entry).
    """
    n = len(Bf)
    tol = 1e-9 * np.abs(Bf).max()
    flat = Bf.reshape(n, -1)
    _, first, counts = np.unique(np.round(flat / (1e3 * tol)), axis=0, return_index=True,
                                 return_counts=True)  # fmt: skip
    mode = flat[first[np.argmax(counts)]]
    return np.all(np.abs(flat - mode) <= tol + 1e-9 * np.abs(mode), axis=1)


def _blocks(element: Element, Bf: np.ndarray, gid: np.ndarray) -> tuple[np.ndarray, int]:
    """The permutation that puts the cubes first (by material within each block), and their count.

    Not split (the identity): every element a cube (count n_el, the voxel mesh's
    uniform path) or none (count 0: every element per element).
    """
    n = len(gid)
    cube = _cube_mask(Bf)
    if cube.all():
        return np.arange(n), n
    if not cube.any():
        return np.arange(n), 0
    perm = np.lexsort((gid, ~cube))  # stable: block first, then material, then mesh order
    return perm, int(cube.sum())


def _layer_scale(mesh: HexMesh, order: np.ndarray) -> np.ndarray | None:
    r"""Each sorted element's stiffness factor s (``cell_data["layer_scale"]``), None if all 1.

    An element with s stands for a one-dimensional layer 1/s times as thick
    (:func:`headimpact.geometry.resolve_layer`, ``anatomical=True``): its material's
    stress and stored energy are multiplied by s and its density divided by s, so its
    rows keep the compliance, impedance and wave travel time of the layer it stands for,
    and its stable step is that of the unscaled row (c → s c over h → s h).
    """
    s = mesh.cell_data.get("layer_scale") if mesh.cell_data else None
    if s is None:
        return None
    s = np.asarray(s, dtype=float)
    if s.shape != (mesh.n_elements,) or not np.all(np.isfinite(s) & (s > 0)):
        raise InputError(
            f"cell_data['layer_scale'] must be finite and > 0 with shape ({mesh.n_elements},) "
            "(a resolved layer's thickness ratio per element, 1 elsewhere)"
        )
    s = s[order]
    return None if np.all(s == 1.0) else s


def _metric(Bf: np.ndarray) -> np.ndarray:
    """xx, yy, zz, xy, xz, yz of M = Σ_a B_a ⊗ B_a of each element, (6, n_el), 1/m²."""
    M = np.einsum("nai,naj->ijn", Bf, Bf)
    return np.stack([M[0, 0], M[1, 1], M[2, 2], M[0, 1], M[0, 2], M[1, 2]])


def _element_arrays(element: Element, Xe: np.ndarray, Bf: np.ndarray, V: np.ndarray,
                    mats: list, gid: np.ndarray, f, n_uniform: int,
                    scale: np.ndarray | None = None):  # fmt: skip
    """The per-element fields of :class:`Arrays` in dtype ``f``, L_e and ρ V.

    ``Xe`` (n_el, 8, 3) sorted corner coordinates, m, with their gradients ``Bf`` and
    volumes ``V`` (:func:`reference_geometry`); ``gid`` the material of each;
    the first ``n_uniform`` elements are cubes (:func:`_blocks`): all of them (one
    shared B), some (``element`` is then a :class:`BlockedElement`) or none;
    ``scale`` each element's stiffness factor (:func:`_layer_scale`; None: 1).
    """
    s = np.ones(len(gid)) if scale is None else scale
    rho = np.array([mats[g].density for g in gid]) / s
    mu = np.array([mats[g].shear_modulus for g in gid]) * s
    bulk = np.array([mats[g].bulk_modulus for g in gid]) * s
    c = np.array([mats[g].wave_speed() for g in gid]) * s
    share = [tension_share(m) for m in mats]
    data = element.prepare(Reference(Bf, V, Xe), mu, bulk)
    length = V ** (1.0 / 3.0)

    def cast(d):
        return type(d)(*(np.asarray(x).astype(f) for x in d))

    if isinstance(element, BlockedElement):
        B = Blocks(Bf[0].astype(f), np.transpose(Bf[n_uniform:], (1, 2, 0)).astype(f))
        data = Blocks(cast(data.uniform), cast(data.rest))
    else:
        B = (Bf[0] if n_uniform == len(gid) else np.transpose(Bf, (1, 2, 0))).astype(f)
        data = cast(data)
    fields = {
        "B": B,
        "element": data,
        "volume": V.astype(f),
        "lame": np.stack([bulk - 2.0 * mu / 3.0, mu]).astype(f),
        "tension": np.array([share[g] for g in gid]).astype(f),
        "rho_c": np.stack([rho, c], axis=1).astype(f),
        "metric": _metric(Bf).astype(f),
    }
    return fields, length, rho * V


def _nodal(mesh: HexMesh, conn: np.ndarray, element_mass: np.ndarray, fixed_dofs):
    """Lumped mass (≥ the smallest positive one), the free-dof mask (3, n_nodes) and skull."""
    n_nodes = mesh.n_nodes
    mass = np.bincount(conn.ravel(), weights=np.repeat(element_mass / 8.0, 8), minlength=n_nodes)
    skull = np.asarray(mesh.skull_nodes, dtype=bool)
    free = np.ones((3, n_nodes))
    free[:, skull | (mass <= 0)] = 0.0
    if fixed_dofs is not None:
        free[np.asarray(fixed_dofs, dtype=bool).T] = 0.0
    tiny = mass[mass > 0].min() if np.any(mass > 0) else 1.0
    return np.maximum(mass, tiny), free, skull


def build_model(
    mesh: HexMesh,
    materials: Mapping,
    dtype: Any,
    element: Element,
    *,
    center: Any = None,
    fixed_dofs: np.ndarray | None = None,
) -> Model:
    r"""Prepare element and node arrays for the explicit solver.

    Parameters
    ----------
    mesh : HexMesh
    materials : mapping region name (or id) → Material
        Regions missing from it are an error, except ``skull`` (rigid).
    dtype : numpy dtype
        Working precision of the arrays.
    element : Element
        The hexahedron formulation (its constants from :meth:`Element.prepare`).
    center : array (3,), optional
        Rotation centre in m (default the origin, the head's centre of mass).
    fixed_dofs : ndarray (n_nodes, 3) bool, optional
        Extra fixed degrees of freedom (symmetry planes, tests).
    """
    center = np.zeros(3) if center is None else np.asarray(center, dtype=float)
    region = np.asarray(mesh.region)
    mats, order, gid_sorted = _sort_by_material(region, materials)
    Xe = np.asarray(mesh.nodes)[np.asarray(mesh.elements)[order]]
    Bf, V = reference_geometry(Xe)
    perm, n_uniform = _blocks(element, Bf, gid_sorted)
    order, gid_sorted, Xe, Bf, V = order[perm], gid_sorted[perm], Xe[perm], Bf[perm], V[perm]
    split = 0 < n_uniform < len(order)
    if split:
        element = BlockedElement(element, n_uniform, len(order))
    conn = np.asarray(mesh.elements)[order].astype(np.int32)
    f = np.dtype(dtype)
    scale = _layer_scale(mesh, order)
    fields, length, m_el = _element_arrays(element, Xe, Bf, V, mats, gid_sorted, f, n_uniform,
                                           scale)  # fmt: skip
    mass, free, skull = _nodal(mesh, conn, m_el, fixed_dofs)
    arrays = Arrays(
        conn=conn.T.copy(),
        **fields,
        incidence=_incidence(conn.T, mesh.n_nodes),
        mass=mass.astype(f),
        free=free.astype(f),
        X=(np.asarray(mesh.nodes) - center).T.astype(f),
        brain=np.isin(region[order], [REGION_ID[n] for n in BRAIN_BULK]),
        scale=None if scale is None else scale.astype(f),
    )
    return Model(
        arrays=arrays,
        groups=_groups(mats, gid_sorted, region[order], n_uniform if split else len(order)),
        order=order,
        n_elements_total=mesh.n_elements,
        region=region[order],
        n_uniform=n_uniform,
        skull_nodes=skull,
        center=center,
        characteristic_length=length,
        element=element,
        element_mass=np.asarray(m_el, float),
    )
