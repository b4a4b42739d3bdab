r"""Smoothed voxel boundaries: interface nodes moved onto the smooth surface they stand for.

A voxel mesh represents a curved interface by a staircase. The standard remedy
keeps the connectivity and moves the interface nodes towards the smooth
surface (e.g. the constrained fairing of voxel meshes by Boyd & Müller 2006,
doi:10.1016/j.jbiomech.2005.03.006). Here the surfaces are known ellipsoids
centred at the origin, so a node x moves along its ray to x / ρ(x),
ρ(x) = √Σ (x_i/s_i)², the point of the ellipsoid with semi-axes s.

Element quality is kept by construction: after the move, every element's
scaled corner Jacobians (det[e1, e2, e3]/(|e1||e2||e3|) of the three edges at
each of the 8 corners, 1 for a cube) must be at least ``min_quality``; the move
of every node of an element below it is shortened by a factor 0.8, repeatedly
(at worst back to the voxel), so no element is inverted. (Halving instead left
the nodes twice as far from the surface on average, 0.2 h against 0.08 h at
4–8 mm voxels of a 70 mm sphere, for no element below quality 0.27.)
"""

from __future__ import annotations

import numpy as np

from headimpact.errors import ParameterError
from headimpact.geometry._hexmesh import face_pairs

__all__ = ["corner_quality", "snap_to_ellipsoids", "smooth_interfaces", "interface_faces"]

_SHRINK = 0.8

# Edge neighbours of each corner of a VTK hexahedron, in right-handed order.
_CORNER_EDGES = np.array(
    [[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7], [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]]
)


def corner_quality(nodes: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """Minimum scaled corner Jacobian of each hexahedron, shape (n_elements,).

    1 for a right-angled box, ≤ 0 for an inverted or degenerate corner.

    Parameters
    ----------
    nodes : ndarray (n_nodes, 3)
    elements : ndarray (n_elements, 8), VTK_HEXAHEDRON order
    """
    x = nodes[elements]  # (e, 8, 3)
    e = x[:, _CORNER_EDGES, :] - x[:, :, None, :]  # (e, 8, 3 edges, 3)
    det = np.linalg.det(e)
    norm = np.prod(np.linalg.norm(e, axis=-1), axis=-1)
    return np.min(det / np.where(norm > 0, norm, 1.0), axis=1)


def snap_to_ellipsoids(
    nodes: np.ndarray,
    elements: np.ndarray,
    targets: list[tuple[np.ndarray, np.ndarray]],
    min_quality: float = 0.2,
    max_shrinks: int = 40,
    guarded: np.ndarray | None = None,
) -> np.ndarray:
    """Move groups of nodes radially onto ellipsoids, keeping every element valid.

    Parameters
    ----------
    nodes : ndarray (n_nodes, 3), m
    elements : ndarray (n_elements, 8)
    targets : list of (node_mask (n_nodes,) bool, semi_axes (3,) m)
        Each group of nodes and the ellipsoid (centred at the origin) it moves to.
    min_quality : float
        Smallest scaled corner Jacobian allowed, in (0, 1).
    max_shrinks : int
        Times a move may be shortened (× 0.8) before the node stays where it was.
    guarded : ndarray (n_elements,) bool, optional
        Elements whose quality is guarded (default all; e.g. leave out rigid
        elements, whose shape the solver never uses).

    Returns
    -------
    ndarray (n_nodes, 3)
        Moved coordinates; every guarded element's corner quality ≥
        ``min_quality`` (or its voxel's, if that is lower).
    """
    if not 0 < min_quality < 1:
        raise ParameterError("min_quality", min_quality, "0 < min_quality < 1")
    nodes = np.asarray(nodes, dtype=float)
    if guarded is not None:
        elements = elements[np.asarray(guarded, bool)]
    move = np.zeros_like(nodes)
    for mask, axes in targets:
        x = nodes[mask]
        rho = np.sqrt(np.sum((x / np.asarray(axes, float)) ** 2, axis=1))
        move[mask] = x / np.where(rho > 0, rho, 1.0)[:, None] - x
    return nodes + _guarded(nodes, elements, move, min_quality, max_shrinks)


def _guarded(nodes, elements, move, min_quality: float, max_shrinks: int) -> np.ndarray:
    """``move`` shortened (× 0.8 per pass) at the nodes of every element below the floor.

    The floor is ``min_quality``, or an element's quality before the move if that is
    lower; all moves at 0 is the mesh as it was, so the loop ends.
    """
    floor = np.minimum(corner_quality(nodes, elements), min_quality)
    scale = np.ones(len(nodes))
    moved = np.any(move != 0, axis=1)
    while True:
        bad = corner_quality(nodes + scale[:, None] * move, elements) < floor
        nodes_bad = np.zeros(len(nodes), bool)
        nodes_bad[elements[bad].ravel()] = True
        nodes_bad &= moved & (scale > 0)
        if not nodes_bad.any():
            break
        scale[nodes_bad] *= _SHRINK
        scale[scale < _SHRINK**max_shrinks] = 0.0
    return scale[:, None] * move


def interface_faces(elements: np.ndarray, side_a: np.ndarray, side_b: np.ndarray) -> np.ndarray:
    """The faces (f, 4) shared by an element of ``side_a`` and one of ``side_b`` (masks).

    Each face is ordered so that its right-hand normal points out of ``side_a``.
    """
    faces, owner, i, j = face_pairs(elements)
    a, b = owner[i], owner[j]
    a_first = side_a[a] & side_b[b]
    b_first = side_b[a] & side_a[b]
    return np.concatenate([faces[i[a_first]], faces[j[b_first]]])


def quad_edges(faces: np.ndarray) -> np.ndarray:
    """The distinct edges (m, 2) of quadrilaterals ``faces`` (f, 4), each as (low, high)."""
    edges = np.concatenate([faces[:, [k, (k + 1) % 4]] for k in range(4)])
    return np.unique(np.sort(edges, axis=1), axis=0)


def taubin(x: np.ndarray, edges: np.ndarray, free: np.ndarray, iterations: int = 30,
           pass_band: float = 0.1) -> np.ndarray:  # fmt: skip
    r"""Taubin's λ|μ low-pass filter of the points ``x`` over the graph ``edges``.

    ``iterations`` pairs of :math:`x \leftarrow x + \lambda \Delta x`,
    :math:`x \leftarrow x + \mu \Delta x` at the ``free`` points (Δ the umbrella operator,
    the mean of the neighbours minus the point; λ = 0.5, 1/λ + 1/μ = k_PB = ``pass_band``;
    Taubin 1995, doi:10.1145/218380.218473). Returns the filtered copy (n, 3).
    """
    lam = 0.5
    mu = 1.0 / (pass_band - 1.0 / lam)
    x = np.array(x, dtype=float)
    deg = np.bincount(edges.ravel(), minlength=len(x)).astype(float)
    for _ in range(iterations):
        for w in (lam, mu):
            s = np.zeros_like(x)
            np.add.at(s, edges[:, 0], x[edges[:, 1]])
            np.add.at(s, edges[:, 1], x[edges[:, 0]])
            lap = s / np.maximum(deg, 1)[:, None] - x
            x[free] += w * lap[free]
    return x


def smooth_interfaces(
    nodes: np.ndarray,
    elements: np.ndarray,
    classes: np.ndarray,
    interfaces: list[tuple[int, int]],
    spacing: float,
    *,
    parts: np.ndarray | None = None,
    iterations: int = 30,
    pass_band: float = 0.1,
    max_move: float = 0.6,
    min_quality: float = 0.2,
    max_shrinks: int = 40,
    guarded: np.ndarray | None = None,
) -> np.ndarray:
    r"""Smooth the staircases between classes of elements by Taubin's λ|μ filter.

    For surfaces with no formula (a segmented head), the interface nodes are faired
    over the graph of the interface's face edges with Taubin's low-pass filter
    (Taubin 1995, doi:10.1145/218380.218473): alternately
    :math:`x \leftarrow x + \lambda \Delta x` and :math:`x \leftarrow x + \mu \Delta x`
    (Δ the umbrella operator, the mean of the neighbours minus the node), with
    :math:`1/\lambda + 1/\mu = k_{PB}` (``pass_band``), which removes the staircase's
    short wavelengths without the shrinking of plain Laplacian smoothing, so the
    volume each interface encloses is nearly kept (it is a constrained smoothing of a
    voxel mesh in the sense of Boyd & Müller 2006, doi:10.1016/j.jbiomech.2005.03.006).
    What is left of the volume change (a folded staircase's pits fill, its crowns are
    cut) is taken back by the smallest shift of the interface's free nodes along their
    normals that gives each part of side a its volume back (``parts``: e.g. the
    regions, so that grey matter does not pass volume to the white matter under it;
    side b then keeps its volume too, as the free nodes move inside a ∪ b).

    A node on more than one interface, or touching an element of neither of its
    interface's two classes (a tie to a third tissue, the rim where an interface
    ends), stays where it is. Each move is at most ``max_move`` × ``spacing``, and
    is shortened (× 0.8) at the nodes of every guarded element whose scaled corner
    Jacobian would fall below ``min_quality`` (as :func:`snap_to_ellipsoids`), so
    no element is inverted.

    Parameters
    ----------
    nodes : ndarray (n_nodes, 3), m
    elements : ndarray (n_elements, 8), VTK_HEXAHEDRON order
    classes : ndarray (n_elements,) int
        A class per element (e.g. 0 brain, 1 CSF, 2 dura, 3 skull).
    interfaces : list of (class a, class b)
        The interfaces to smooth.
    spacing : float
        The voxel size h, m.
    iterations : int
        λ|μ pairs.
    pass_band : float
        k_PB, 0 < k_PB < 1.
    parts : ndarray (n_elements,) int, optional
        Parts of side a whose volumes are kept each (default: side a as one).
    max_move : float
        Largest move in units of ``spacing``.
    min_quality, max_shrinks, guarded
        As :func:`snap_to_ellipsoids`.

    Returns
    -------
    ndarray (n_nodes, 3)
    """
    if not 0 < min_quality < 1:
        raise ParameterError("min_quality", min_quality, "0 < min_quality < 1")
    if not 0 < pass_band < 1:
        raise ParameterError("pass_band", pass_band, "0 < k_PB < 1", "Taubin's 0.1 is usual")
    nodes = np.asarray(nodes, dtype=float)
    classes = np.asarray(classes)
    # the classes each node touches
    touched = {}
    for c in np.unique(classes):
        hit = np.zeros(len(nodes), bool)
        hit[elements[classes == c].ravel()] = True
        touched[int(c)] = hit
    count = np.zeros(len(nodes), int)
    groups = []
    parts = np.zeros(len(elements), int) if parts is None else np.asarray(parts)
    for a, b in interfaces:
        faces = interface_faces(elements, classes == a, classes == b)
        on = np.zeros(len(nodes), bool)
        on[faces.ravel()] = True
        others = [touched[c] for c in touched if c not in (a, b)]
        free = on & ~np.any(others, axis=0) if others else on.copy()
        count += on
        groups.append((faces, classes == a, free))
    move = np.zeros_like(nodes)
    for faces, _, free in groups:
        free &= count == 1
        x = taubin(nodes, quad_edges(faces), free, iterations, pass_band)
        d = x - nodes
        size = np.linalg.norm(d, axis=1, keepdims=True)
        d *= np.minimum(1.0, max_move * spacing / np.maximum(size, 1e-300))
        move[free] = d[free]
    el = elements if guarded is None else elements[np.asarray(guarded, bool)]
    move = _guarded(nodes, el, move, min_quality, max_shrinks)
    for _ in range(3):  # the volumes back, then the quality floor again (which may cost some)
        for _, side_a, free in groups:
            move += _volume_shift(nodes, elements[side_a], parts[side_a], move, free)
        move = _guarded(nodes, el, move, min_quality, max_shrinks)
    return nodes + move


# 2×2×2 Gauss points of the reference cube [-1, 1]³ (VTK corner signs): exact for the
# volume of a trilinear hexahedron, whose det J is of degree ≤ 2 in each coordinate.
_SIGNS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
     [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float,
)  # fmt: skip
_GAUSS = _SIGNS / np.sqrt(3.0)
# dN_a/dξ at each Gauss point: (g, a, 3)
_DN = np.stack([
    np.stack([_SIGNS[:, 0] * (1 + _SIGNS[:, 1] * g[1]) * (1 + _SIGNS[:, 2] * g[2]),
              _SIGNS[:, 1] * (1 + _SIGNS[:, 0] * g[0]) * (1 + _SIGNS[:, 2] * g[2]),
              _SIGNS[:, 2] * (1 + _SIGNS[:, 0] * g[0]) * (1 + _SIGNS[:, 1] * g[1])], axis=1) / 8
    for g in _GAUSS
])  # fmt: skip


def hex_volumes(nodes: np.ndarray, elements: np.ndarray, gradient: bool = False):
    """Exact volumes of trilinear hexahedra (m³), and with ``gradient`` ∂V/∂x (e, 8, 3)."""
    x = nodes[elements]  # (e, 8, 3)
    J = np.einsum("eai,gaj->geij", x, _DN)  # (g, e, 3 x, 3 ξ)
    det = np.linalg.det(J)
    V = det.sum(axis=0)
    if not gradient:
        return V
    # ∂ det J / ∂ x_ai = det J (J⁻ᵀ)_ij dN_a/dξ_j
    cof = det[..., None, None] * np.linalg.inv(J).transpose(0, 1, 3, 2)
    return V, np.einsum("geij,gaj->eai", cof, _DN)


def _volume_shift(nodes, elements, parts, d, free) -> np.ndarray:
    """The least shift along the surface normals that gives each part its volume back.

    ΔV_p is each part's exact volume change under ``d`` (every move so far, of this
    interface and the others); a shift s_n n̂_n of the free nodes changes it by
    (A s)_p to first order, A_pn = n̂_n · Σ_{e ∈ p ∋ n} ∂V_e/∂x_n. The minimum-norm s
    with A s = −ΔV, two Newton steps.
    """
    ids, p = np.unique(parts, return_inverse=True)
    V0 = np.bincount(p, hex_volumes(nodes, elements), len(ids))
    cols = np.flatnonzero(free)
    near = np.any(free[elements], axis=1)
    els, pn = elements[near], p[near]
    shift = np.zeros_like(nodes)
    for _ in range(2):
        x = nodes + d + shift
        V = np.bincount(p, hex_volumes(x, elements), len(ids))
        _, dV = hex_volumes(x, els, gradient=True)
        # node normals: the direction that grows side a (its elements' volume gradient)
        g = np.zeros_like(nodes)
        np.add.at(g, els.ravel(), dV.reshape(-1, 3))
        normal = g / np.maximum(np.linalg.norm(g, axis=1), 1e-300)[:, None]
        A = np.zeros((len(ids), len(nodes)))
        np.add.at(A, (np.repeat(pn, 8), els.ravel()), np.sum(dV * normal[els], axis=2).ravel())
        Af = A[:, cols]
        s = Af.T @ np.linalg.lstsq(Af @ Af.T, V0 - V, rcond=None)[0]
        shift[cols] += s[:, None] * normal[cols]
    return shift
