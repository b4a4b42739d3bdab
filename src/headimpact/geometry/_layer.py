r"""A thin layer resolved across its thickness: the voxel CSF shell replaced by extruded rows.

One voxel of CSF between the brain and a rigid skull passes the skull's motion to
the brain at once: the exact shear slab (brain at 6 mm) reads 0.61 × its peak
with one CSF element across the layer and 0.99 × with eight (issue #17 §1). The
layer's own through-thickness dynamics, not the brain's element size, decide the
accuracy. :func:`resolve_layer` therefore rebuilds the layer from the surface it
covers:

1. The elements of the layer ``L`` (a mask; e.g. the subarachnoid CSF within
   the anatomical thickness of the dura) are removed, and so is everything
   outside them (the ``outer`` regions: dura, skull), which become the rigid
   boundary.
2. The faces between the kept inner elements ``I`` and ``L`` form the inner
   surface S of the layer. Each node a of S gets the offset vector
   :math:`v_a` that moves every incident face f (unit normal :math:`n_f`, out
   of I) by the layer thickness t,

   .. math:: v_a = \arg\min_v \sum_{f \ni a} (v\cdot n_f - t)^2
             \quad(\text{minimum norm}),

   the vertex of the offset surface: exact for the planes of a voxel
   staircase (t n on a flat face, (t, t) at a step's edge, (t, t, t) at a corner).
3. Each face of S is extruded along the offsets into ``rows`` hexahedra of
   thickness t / rows (nodes at a + (k/rows) v_a, k = 1 … rows), shared between
   neighbouring faces, so the layer is one conforming hexahedral mesh tied to I.
   The outermost nodes (k = rows) move with the skull; the new elements inherit
   the region and cell data of the layer voxel each replaces.

So the layer has its anatomical thickness t, whatever the voxel size, and its
shear wave crosses ``rows`` elements — except where :func:`_fit` shortened a column
to keep its elements above the quality floor. That happens where the surface folds
at the scale of the layer (a concave staircase corner with t ≥ h): on the built-in
head the extruded layer's mean normal thickness is 2.87 / 2.55 / 2.06 mm at 6 / 4 / 3 mm
for t = 3 mm, so a resolved series thins its CSF as it refines. With
``anatomical=True`` each extruded element records its face's thickness ratio
s = (normal extent of its columns) / t in ``cell_data["layer_scale"]``, and the
solver gives it the stiffness s and the density 1/s of its material: a
one-dimensional layer s·t thick made of that is the layer t thick (the same
compliance t/μ per area, the same impedance √(ρμ) and the same wave travel time
t/c), and its stable step is the unscaled row's. The outer regions are folded into the rigid
boundary: the dura (E = 31.5 MPa, 63,000 × the CSF's shear modulus) on a rigid
skull carries no strain the brain sees, and a node of I that shared a node with
them keeps moving with the skull. The rows are thin (t / rows), so the layer's
dilatational wave sets the stable step; the study caps the layer's bulk modulus
to keep the brain's step (``headimpact.study``, ``[head] csf_layer``).

The offsets of step 2 are exact for a staircase, but the layer's rigid outer surface is
then the staircase's offset, and on a smoothed (faceted) surface their tangential part is
ill-conditioned: on the smoothed torsion sphere the skull of the extruded layer lies
72.6–81.5 mm out at 6 mm voxels against b = 80 mm, and the twist must squeeze the nearly
incompressible CSF in a gap of varying shape (1.24 × the exact peak, against 0.998 × with
the exact problem's concentric layer; ``benchmarks/NOTES.md``). With ``fair=True`` the
layer stands between faired surfaces instead: S is faired first (Taubin's filter, each
region inside given its volume back, :func:`_faired_surface`), each column then runs t long
along the smoothed normal of S, and the tops are faired along the columns
(:func:`_faired_offsets`, each column's length changed by at most 20 %), so the outer surface
is the parallel surface at t (79.96–80.37 mm on that sphere), as smooth as the quality floor
and that cap let it be on a voxel head.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from headimpact.errors import InputError, ParameterError
from headimpact.geometry._hexmesh import HexMesh, face_pairs
from headimpact.geometry._smooth import quad_edges, smooth_interfaces, taubin
from headimpact.regions import REGION_ID

__all__ = ["LayerReport", "resolve_layer", "shell_within", "MIN_SCALED_JACOBIAN"]

#: Floor of the extruded elements' scaled Jacobian (the smoothing's floor, ``_smooth.py``).
MIN_SCALED_JACOBIAN = 0.2
#: Largest change of a column's length by the fairing of the layer's tops, a fraction of t.
TOP_FAIRING = 0.2
#: Regions whose nodes the fairing of the layer's inner surface leaves in place: the
#: membranes, one element thick and far stiffer than the brain, which a faired node would
#: distort into the elements that set (and, distorted, break) the stable step.
FAIR_KEEPS = ("falx", "tentorium")


@dataclass(frozen=True)
class LayerReport:
    """What :func:`resolve_layer` did (for the build report and the tests).

    Attributes
    ----------
    replaced, kept, outer : int
        Layer elements removed; layer elements kept as voxels (where the surface
        folds tighter than the layer, :func:`_extrusion`); outer-region elements
        folded into the rigid boundary.
    faces, elements : int
        Faces of the layer's inner surface; hexahedra extruded (faces × rows).
    thickness_m : float
        Layer thickness t.
    rows : int
        Elements through the thickness.
    min_scaled_jacobian : float
        Smallest corner scaled Jacobian of the extruded elements (1 = a cuboid).
    offset_spread : float
        Largest |v_a · n_f − t| / t over the surface (0 where the offsets are exact).
    pinned_nodes : int
        Nodes of the kept elements that now move with the skull (they shared a node
        with an outer element).
    mean_thickness_m : float
        The extruded layer's area-weighted normal thickness (t where no column was
        shortened).
    anatomical : bool
        The shortened columns carry their thickness ratio (``cell_data["layer_scale"]``,
        module docstring).
    fair : bool
        The layer stands between faired surfaces (:func:`resolve_layer`'s ``fair``).
    """

    replaced: int
    kept: int
    outer: int
    faces: int
    elements: int
    thickness_m: float
    rows: int
    min_scaled_jacobian: float
    offset_spread: float
    pinned_nodes: int
    mean_thickness_m: float = float("nan")
    anatomical: bool = False
    fair: bool = False

    def as_dict(self) -> dict:
        """Plain-Python fields (JSON)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def shell_within(mesh: HexMesh, layer: np.ndarray, outer: np.ndarray, depth: int) -> np.ndarray:
    """The elements of ``layer`` within ``depth`` node-sharing steps of the ``outer`` elements.

    ``depth = 1``: layer elements that share a node with an outer element; each further
    step adds the layer elements sharing a node with those. (e,) bool.
    """
    if int(depth) != depth or depth < 1:
        raise ParameterError("depth", depth, "an integer >= 1")
    reached = np.zeros(mesh.n_nodes, bool)
    reached[mesh.elements[outer].ravel()] = True
    shell = np.zeros(mesh.n_elements, bool)
    for _ in range(int(depth)):
        grow = layer & ~shell & reached[mesh.elements].any(axis=1)
        if not grow.any():
            break
        shell |= grow
        reached[mesh.elements[grow].ravel()] = True
    return shell


def _surface(mesh: HexMesh, inner: np.ndarray, layer: np.ndarray, *, owners: bool = False):
    """Faces of ``inner`` elements that ``layer`` elements share, ordered out of the inner one.

    Returns (faces (f, 4), layer element (f,)) — and the inner element (f,) with ``owners``.
    """
    faces, owner, i, j = face_pairs(mesh.elements)
    fi, fj = np.concatenate([i, j]), np.concatenate([j, i])  # both orientations
    hit = inner[owner[fi]] & layer[owner[fj]]
    fi, fj = fi[hit], fj[hit]
    if owners:
        return faces[fi], owner[fj], owner[fi]
    return faces[fi], owner[fj]


def _columns(mesh: HexMesh, faces: np.ndarray, donor: np.ndarray, layer: np.ndarray):
    """One column of layer nodes per surface node and *sheet* of the layer around it.

    Around a node p, the layer elements that contain p fall into groups joined
    by faces that contain p. On a voxel staircase two inner voxels may meet at
    an edge or a corner only, with the layer in the other quadrants: p then has
    one sheet of layer per group, and each sheet needs its own column (offset)
    with p as its shared base. Returns (col (f, 4) column of each face corner,
    base (n_col,) the node each column stands on).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    lay = np.flatnonzero(layer)
    pd = np.stack([mesh.elements[lay].ravel(), np.repeat(lay, 8)], axis=1)  # (p, d) vertices
    key = pd[:, 0].astype(np.int64) * mesh.n_elements + pd[:, 1]
    order = np.argsort(key)
    key = key[order]

    def vertex(p, d):
        return order[np.searchsorted(key, p.astype(np.int64) * mesh.n_elements + d)]

    shared, left, owner = _surface(mesh, layer, layer, owners=True)  # faces L elements share
    a = vertex(shared.ravel(), np.repeat(owner, 4))
    b = vertex(shared.ravel(), np.repeat(left, 4))
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(pd), len(pd)))
    _, comp = connected_components(graph, directed=False)
    corner = comp[vertex(faces.ravel(), np.repeat(donor, 4))]
    cols, col = np.unique(corner, return_inverse=True)
    base = np.zeros(len(cols), np.int64)
    base[col] = faces.ravel()
    return col.reshape(faces.shape), base


def _face_normals(nodes: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal (f, 3) of each quadrilateral (from its diagonals) and its area (f,)."""
    x = nodes[faces]  # (f, 4, 3)
    n = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
    size = np.linalg.norm(n, axis=1)
    return n / size[:, None], 0.5 * size


def _offsets(nodes: np.ndarray, faces: np.ndarray, col: np.ndarray, n_col: int, t: float):
    """Least-squares offset v of every column (module docstring), and the largest misfit ÷ t."""
    n = _face_normals(nodes, faces)[0]
    A = np.zeros((n_col, 3, 3))
    b = np.zeros((n_col, 3))
    for c in range(4):
        np.add.at(A, col[:, c], n[:, :, None] * n[:, None, :])
        np.add.at(b, col[:, c], t * n)
    w, Q = np.linalg.eigh(A)  # minimum-norm solution: drop the null directions
    keep = w > 1e-6 * w.max(axis=1, keepdims=True)
    inv = np.where(keep, 1.0 / np.where(keep, w, 1.0), 0.0)
    v = np.einsum("pij,pj,pkj,pk->pi", Q, inv, Q, b)
    misfit = np.abs(np.einsum("fcj,fj->fc", v[col], n) - t).max() / t
    return v, float(misfit)


def _faired_offsets(nodes, faces, col, base, t: float, rows: int, spread: int = 2,
                    iterations: int = 30):  # fmt: skip
    """Columns t long along the surface's smoothed normals, their tops faired (``fair=True``).

    The normal of a column is the area-weighted mean of its faces' normals, then
    ``spread`` times the mean over itself and its neighbours (the faces' edges), so that
    neighbouring columns stay nearly parallel. The tops x_a + t n_a are faired by Taubin's
    filter (:func:`~headimpact.geometry._smooth.taubin`), each column keeping its normal
    (only the filter's normal part is taken: a tilt would shear the thin rows) and changing
    its length by at most :data:`TOP_FAIRING` × t (uncapped, the filter made the 8 mm head's
    columns 0–2 t long, and that mesh diverged at its stable step). On a smooth
    surface the layer is then the parallel surface at t: on the smoothed 6 mm sphere its
    tops lie within 0.4 mm of r = b where the least-squares offsets of the faces' planes
    (:func:`_offsets`, exact on a staircase) spread over 79.4–81.7 mm, as their tangential
    part is ill-conditioned where neighbouring faces are nearly coplanar. A column whose
    rows would fall below the quality floor (a fold of the faired surface) takes the
    direction of those offsets instead. Returns (v, largest |v·n_f − t| / t).
    """
    n, area = _face_normals(nodes, faces)
    N = np.zeros((len(base), 3))
    for c in range(4):
        np.add.at(N, col[:, c], area[:, None] * n)
    edges = quad_edges(col)
    for _ in range(spread):
        s = N.copy()
        np.add.at(s, edges[:, 0], N[edges[:, 1]])
        np.add.at(s, edges[:, 1], N[edges[:, 0]])
        N = s
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    x = nodes[base]
    top = x + t * N
    if iterations:
        top = taubin(top, edges, np.ones(len(base), bool), iterations)
    # along the normals (a tilt would shear the thin rows), each column t ± 20 % long: the
    # filter's full normal move sets columns of the 8 mm head 0–2 t long, and that mesh
    # diverges within 0.5 ms at its stable step (benchmarks/NOTES.md, "The faired layer")
    length = np.clip(
        np.einsum("pi,pi->p", top - x, N), (1 - TOP_FAIRING) * t, (1 + TOP_FAIRING) * t
    )
    v = N * length[:, None]
    bad = _scaled_jacobian(_rows(nodes, faces, col, base, v, rows)) < MIN_SCALED_JACOBIAN
    fold = np.unique(col[bad.reshape(rows, -1).any(axis=0)])
    if len(fold):
        w = _offsets(nodes, faces, col, len(base), t)[0][fold]
        v[fold] = w * (np.linalg.norm(v[fold], axis=1) / np.maximum(np.linalg.norm(w, axis=1),
                                                                    1e-300))[:, None]  # fmt: skip
    misfit = np.abs(np.einsum("fcj,fj->fc", v[col], n) - t).max() / t
    return v, float(misfit)


def _rows(nodes, faces, col, base, v, rows: int) -> np.ndarray:
    """Coordinates (f · rows, 8, 3) of the extruded elements, row by row."""
    level = [nodes[faces]] + [(nodes[base] + (k / rows) * v)[col] for k in range(1, rows + 1)]
    return np.concatenate([np.concatenate([level[k], level[k + 1]], axis=1) for k in range(rows)])


def _fit(nodes, faces, col, base, v, rows: int, floor: float = MIN_SCALED_JACOBIAN):
    """Shorten the columns of every element below ``floor`` (× 0.8, to a sixth at most).

    Where the surface folds tighter than the layer is thick (a pit or groove one
    voxel wide, t ≥ h/2), the offsets of facing walls meet or cross; such columns
    are shortened until each extruded element's scaled Jacobian is at least
    ``floor``, so the layer is locally thinner. Returns (v, faces still below
    the floor (f,) bool).
    """
    scale = np.ones(len(base))
    for i in range(9):  # 0.8^8 ≈ 0.17
        sv = scale[:, None] * v
        bad = _scaled_jacobian(_rows(nodes, faces, col, base, sv, rows)) < floor
        bad = bad.reshape(rows, -1).any(axis=0)
        if not bad.any() or i == 8:
            return sv, bad
        scale[np.unique(col[bad])] *= 0.8
    raise AssertionError("unreachable")


def _plugs(mesh: HexMesh, layer: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """Layer voxels in a groove or pit of the inner surface: inner neighbours on opposite faces.

    Offsetting both walls of a gap one voxel wide by t ≥ h/2 would put the rigid
    outer row inside the gap, between the walls; such voxels are filled instead
    (CSF voxels of the inner part, the layer passing over them), repeated until no
    groove is left.
    """
    faces, owner, i, j = face_pairs(mesh.elements)
    nbr = np.full((mesh.n_elements, 6), -1, np.int64)
    nbr.reshape(-1)[np.concatenate([i, j])] = owner[np.concatenate([j, i])]
    plug = np.zeros(mesh.n_elements, bool)
    for _ in range(50):
        inner = ~layer & ~outer | plug
        inside = np.where(nbr >= 0, inner[np.maximum(nbr, 0)], False)
        groove = layer & ~plug & (inside[:, [0, 2, 3]] & inside[:, [1, 4, 5]]).any(axis=1)
        if not groove.any():
            break
        plug |= groove
    return plug


def _spacing(mesh: HexMesh, layer: np.ndarray) -> float:
    """The layer voxels' edge h (m): the cube root of their median corner volume."""
    corner = mesh.nodes[mesh.elements[layer]]
    return float(np.cbrt(np.median(np.abs(np.linalg.det(corner[:, [1, 3, 4]] - corner[:, [0]])))))


def _faired_surface(mesh: HexMesh, layer: np.ndarray, outer: np.ndarray) -> HexMesh:
    """``mesh`` with the inner surface of ``layer`` faired (``fair=True``, step 1).

    :func:`~headimpact.geometry._smooth.smooth_interfaces` on the interface between the
    elements inside the layer and the layer: Taubin's filter, each region inside given its
    volume back, no inner element's scaled corner Jacobian below the floor; nodes tied to
    an outer element stay, and so do those of the membranes (:data:`FAIR_KEEPS`). The
    layer's own elements are rebuilt afterwards.
    """
    # The outer elements join the layer's class, so that a surface node the dura touches at
    # an edge or a corner only (a staircase across a one-voxel layer; it moves with the brain
    # once the layer is resolved, _untie) is faired too; an inner element that shares a face
    # with an outer one (a tie, e.g. the foramen) is a class of its own, so its nodes stay.
    tie = np.zeros(mesh.n_elements, bool)
    _, owner_in = _surface(mesh, outer, ~layer & ~outer)
    tie[owner_in] = True
    tie |= np.isin(mesh.region, [REGION_ID[r] for r in FAIR_KEEPS])
    classes = np.where(layer | outer, 1, np.where(tie, 2, 0))
    nodes = smooth_interfaces(mesh.nodes, mesh.elements, classes, [(0, 1)], _spacing(mesh, layer),
                              parts=mesh.region, min_quality=MIN_SCALED_JACOBIAN,
                              guarded=~outer)  # fmt: skip
    return replace(mesh, nodes=nodes, voxel_size=None)


def _extrusion(mesh: HexMesh, layer: np.ndarray, outer: np.ndarray, t: float, rows: int,
               fair: bool = False):  # fmt: skip
    """Faces, columns and offsets of the layer over the inner part and its plugs.

    The grooves and pits of the inner surface narrower than twice the layer are
    filled (:func:`_plugs`), and the layer runs over the plugs' outer faces too. A
    layer voxel whose extruded element stays below the quality floor even with its
    columns shortened to a sixth (a one-voxel protrusion's tip) is kept as a plug
    as well, until every extruded element passes. Returns (layer, faces, source
    (the element whose region and cell data each face's rows take), col, base, v,
    misfit).
    """
    given, layer = layer, layer.copy()
    if not layer.any():
        raise InputError("the layer shares no face with the elements inside it (it is empty)")
    h = _spacing(mesh, layer)
    if 2.0 * t >= h * (1.0 - 1e-9):
        layer &= ~_plugs(mesh, layer, outer)
    free: set = set()  # plug faces the layer cannot cover: they stay a free CSF surface
    for _ in range(40):
        plugged = given & ~layer
        inner = ~layer & ~outer
        f1, d1 = _surface(mesh, inner, layer)
        f2, d2, o2 = _surface(mesh, inner & plugged, outer, owners=True)
        cover = np.array([tuple(sorted(f)) not in free for f in f2.tolist()], bool)
        f2, d2, o2 = f2[cover], d2[cover], o2[cover]
        faces, donor = np.concatenate([f1, f2]), np.concatenate([d1, d2])
        source = np.concatenate([d1, o2])
        if len(faces) == 0:
            raise InputError("the layer shares no face with the elements inside it")
        col, base = _columns(mesh, faces, donor, layer | outer)
        if fair:
            v, misfit = _faired_offsets(mesh.nodes, faces, col, base, float(t), rows)
        else:
            v, misfit = _offsets(mesh.nodes, faces, col, len(base), float(t))
        v, bad = _fit(mesh.nodes, faces, col, base, v, rows)
        if not bad.any():
            return layer, faces, source, col, base, v, misfit
        free |= {tuple(sorted(f)) for f in f2[bad[len(f1) :]].tolist()}
        layer[d1[bad[: len(f1)]]] = False
    raise InputError(
        "the layer could not be extruded with every element above the quality "
        f"floor {MIN_SCALED_JACOBIAN} (a surface folded tighter than the layer)"
    )


def _untie(mesh: HexMesh, inner: np.ndarray, tie: np.ndarray, outer: np.ndarray, first: int):
    """Connectivity with outer elements on copies of the inner nodes they touch at an edge/corner.

    A kept node that an outer element shares only through an edge or a corner
    (a voxel staircase across a one-voxel CSF) was tied to the dura; once the
    layer is resolved it lies on the layer's inner surface and must move with the
    brain. Nodes of a face that a ``tie`` element (an inner element that was not
    part of the layer, e.g. the foramen on the skull) shares with an outer one stay
    tied; a layer voxel kept as a voxel (:func:`_extrusion`) is a plug of CSF that
    moves with the brain around it, not a tie to the skull.
    Returns (elements, coordinates of the copies numbered from ``first``).
    """
    faces, _ = _surface(mesh, tie, outer)
    tied = np.zeros(mesh.n_nodes, bool)
    tied[faces.ravel()] = True
    touched = np.zeros(mesh.n_nodes, bool)
    touched[mesh.elements[inner].ravel()] = True
    out_nodes = np.unique(mesh.elements[outer])
    split = out_nodes[touched[out_nodes] & ~tied[out_nodes]]
    copy_of = np.full(mesh.n_nodes, -1, np.int64)
    copy_of[split] = first + np.arange(len(split))
    elements = mesh.elements.astype(np.int64).copy()
    sub = elements[outer]
    elements[outer] = np.where(copy_of[sub] >= 0, copy_of[sub], sub)
    return elements, mesh.nodes[split]


def _scaled_jacobian(x: np.ndarray) -> np.ndarray:
    """Smallest corner scaled Jacobian of each hexahedron, x (e, 8, 3) in VTK order."""
    nbr = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7], [7, 5, 0], [4, 6, 1],
                    [5, 7, 2], [6, 4, 3]])  # fmt: skip
    e = x[:, nbr] - x[:, :, None, :]  # (e, 8, 3, 3)
    e /= np.maximum(np.linalg.norm(e, axis=3, keepdims=True), 1e-300)
    return np.linalg.det(e).min(axis=1)


def _assembled(mesh, nodes, elements, region, cell, top: int):
    """The new mesh (unused nodes dropped) and the skull mask over ``nodes`` (top rows from top)."""
    used = np.zeros(len(nodes), bool)
    used[elements.ravel()] = True
    remap = np.cumsum(used) - 1
    skull = np.zeros(len(nodes), bool)
    skull[elements[region == REGION_ID["skull"]].ravel()] = True
    skull[top:] = True  # the outermost row and the outer elements' copies move with the skull
    out = HexMesh(nodes=nodes[used], elements=remap[elements].astype(np.int32), region=region,
                  skull_nodes=skull[used], voxel_size=None, cell_data=cell,
                  image_to_head=mesh.image_to_head)  # fmt: skip
    return out, skull


def _validated(mesh: HexMesh, layer, thickness, rows) -> tuple[np.ndarray, int]:
    layer = np.asarray(layer, bool)
    if layer.shape != (mesh.n_elements,):
        raise InputError(f"layer must be a mask of the {mesh.n_elements} elements")
    if not (np.isfinite(thickness) and thickness > 0):
        raise ParameterError("thickness", thickness, "a layer thickness > 0 m")
    if int(rows) != rows or rows < 1:
        raise ParameterError("rows", rows, "an integer >= 1", "elements through the layer")
    return layer, int(rows)


def resolve_layer(
    mesh: HexMesh,
    layer: np.ndarray,
    thickness: float,
    rows: int,
    outer: tuple[str, ...] = ("dura", "skull"),
    anatomical: bool = False,
    fair: bool = False,
) -> tuple[HexMesh, LayerReport, np.ndarray]:
    """Replace the elements ``layer`` by ``rows`` extruded rows of ``thickness`` (module docstring).

    Parameters
    ----------
    mesh : HexMesh
    layer : ndarray of bool, shape (n_elements,)
        The layer's elements (e.g. :func:`shell_within` of the CSF).
    thickness : float
        Layer thickness t in m (its anatomical thickness, not the voxel size).
    rows : int
        Elements through the thickness, >= 1.
    outer : tuple of str
        Regions outside the layer; folded into the rigid skull (their elements
        become ``skull``, all their nodes move with it).
    anatomical : bool
        Record each extruded element's thickness ratio s (≤ 1 where its columns
        were shortened) in ``cell_data["layer_scale"]`` (1 for every other element),
        so that the solver runs the layer at its anatomical thickness's compliance
        (module docstring). Default False: the layer as extruded.
    fair : bool
        Build the layer between faired surfaces: the inner surface faired first
        (:func:`_faired_surface`), then columns ``thickness`` long along its smoothed
        normals with their tops faired too (:func:`_faired_offsets`), so that the rigid
        outer surface is smooth, not the offset of a staircase or of a faceted surface,
        which a twist of the brain inside it would squeeze (``benchmarks/NOTES.md``, "The
        sphere's extruded layer squeezes"). Default False: the offsets of the faces' planes.

    Returns
    -------
    (HexMesh, LayerReport, index)
        Kept elements first, in their order, then the extruded ones face by face,
        row by row; ``voxel_size`` None. ``index`` (n_elements,): each old
        element's index in the new mesh, -1 where it was replaced.
    """
    given, rows = _validated(mesh, layer, thickness, rows)
    is_outer = np.isin(mesh.region, [REGION_ID[r] for r in outer]) & ~given
    if fair:
        mesh = _faired_surface(mesh, given, is_outer)
    layer, faces, donor, local, surf, v, misfit = _extrusion(mesh, given, is_outer, thickness, rows,
                                                             bool(fair))  # fmt: skip
    inner = ~layer & ~is_outer
    n0 = mesh.n_nodes
    # node of column p at level k (1..rows): n0 + (k-1) * len(surf) + p
    new_nodes = np.concatenate([mesh.nodes[surf] + (k / rows) * v for k in range(1, rows + 1)])
    level = [faces] + [n0 + (k - 1) * len(surf) + local for k in range(1, rows + 1)]
    new_el = np.concatenate([np.concatenate([level[k], level[k + 1]], axis=1)
                             for k in range(rows)])  # fmt: skip
    new_donor = np.tile(donor, rows)
    keep = ~layer
    region = np.concatenate([np.where(is_outer, REGION_ID["skull"], mesh.region)[keep],
                             mesh.region[new_donor]])  # fmt: skip
    old, copies = _untie(mesh, inner, inner & ~given, is_outer, n0 + rows * len(surf))
    elements = np.concatenate([old[keep], new_el]).astype(np.int32)
    nodes = np.concatenate([mesh.nodes, new_nodes, copies])
    cell = {k: np.concatenate([np.asarray(a)[keep], np.asarray(a)[new_donor]])
            for k, a in mesh.cell_data.items()}  # fmt: skip
    normal, area = _face_normals(mesh.nodes, faces)
    ratio = np.einsum("fcj,fj->f", v[local], normal) / (4.0 * thickness)  # per face
    if anatomical:
        cell["layer_scale"] = np.concatenate([np.ones(int(keep.sum())), np.tile(ratio, rows)])
    out, skull = _assembled(mesh, nodes, elements, region, cell, n0 + (rows - 1) * len(surf))
    pinned = int(np.count_nonzero(skull[np.unique(old[inner])]))
    sj = _scaled_jacobian(nodes[new_el])
    report = LayerReport(int(layer.sum()), int(given.sum() - layer.sum()), int(is_outer.sum()),
                         len(faces), len(new_el), float(thickness), rows, float(sj.min()),
                         misfit, pinned, float(thickness * np.sum(ratio * area) / np.sum(area)),
                         bool(anatomical), bool(fair))  # fmt: skip
    index = np.where(keep, np.cumsum(keep) - 1, -1)
    return out, report, index
