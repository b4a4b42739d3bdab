"""Voxel models of the two verification bodies and their rigid-boundary kinematics.

- :func:`shear_slab_mesh`: brain layer between two CSF layers and two rigid
  plates (skull elements), long in x with free ends, a few elements in z with
  free faces. Layer interfaces lie on element faces at every resolution: each
  layer holds ⌈thickness/h⌉ equal element rows, so at resolutions that divide
  both thicknesses (6, 3, 2 mm for 30/6 mm) it is the plain voxel mesh and
  otherwise boxes up to h thick in y (exact parallelepipeds, where the
  one-point hexahedron is exact for linear fields).
- :func:`torsion_sphere_mesh`: :func:`headimpact.geometry.sphere_phantom`
  (voxel staircase; ``smooth=True`` moves the interface nodes onto the spheres).
- :func:`radial_layer`: the smoothed sphere's brain with its CSF as concentric shells
  r = a … b, the layer of the exact problem (the head's extruded layer,
  :func:`headimpact.geometry.resolve_layer`, is the other way to resolve it).
- :class:`HalfSineTranslation`: plates translating in x (a linear-acceleration
  kinematics for the solver's skull frame); the sphere rotates with
  :func:`headimpact.loading.single_axis` about z.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from headimpact.errors import ParameterError
from headimpact.geometry import (
    REGION_ID,
    HexMesh,
    corner_quality,
    interface_faces,
    snap_to_ellipsoids,
    sphere_phantom,
    voxels_to_mesh,
)

__all__ = [
    "BRAIN_REGION",
    "HalfSineTranslation",
    "shear_slab_mesh",
    "torsion_sphere_mesh",
    "radial_layer",
    "middle_third",
]

#: Region of the brain elements of both bodies (a brain-bulk region).
BRAIN_REGION = "white_matter"


@dataclass(frozen=True)
class HalfSineTranslation:
    r"""Rigid boundary translating in x: v(t) = v_p sin(πt/Δt) for 0 ≤ t < Δt, then at rest.

    Kinematics contract of ARCHITECTURE.md (jnp-traceable, scalar t in s, (3,)):
    ``linear_acceleration`` a_x = v_p (π/Δt) cos(πt/Δt) on [0, Δt), m/s²; no rotation.

    Parameters
    ----------
    peak : float
        v_p, m/s.
    pulse : float
        Δt, s.
    duration : float
        End of the run, s.
    """

    peak: float = 0.1
    pulse: float = 0.015
    duration: float = 0.215

    def linear_acceleration(self, t):
        """(a_x, 0, 0) in m/s² at time t (s)."""
        a = self.peak * jnp.pi / self.pulse * jnp.cos(jnp.pi * t / self.pulse)
        a = jnp.where((t >= 0) & (t < self.pulse), a, 0.0)
        return jnp.stack([a, 0.0 * a, 0.0 * a])

    def angular_velocity(self, t):
        """Zero (rad/s): the plates do not rotate."""
        return jnp.zeros(3) * t

    def angular_acceleration(self, t):
        """Zero (rad/s²)."""
        return jnp.zeros(3) * t


def _layer_edges(thicknesses, h):
    """Node positions through stacked layers, ⌈t/h⌉ equal rows per layer, from 0."""
    edges = [0.0]
    for t in thicknesses:
        n = int(np.ceil(t / h - 1e-9))
        edges.extend(edges[-1] + t * np.arange(1, n + 1) / n)
    return np.asarray(edges)


def shear_slab_mesh(
    resolution: float,
    brain_half_thickness: float = 0.03,
    csf_thickness: float = 0.006,
    length_factor: float = 6.0,
    n_z: int = 3,
) -> HexMesh:
    """Hexahedral slab: plate | CSF | brain | CSF | plate across y, centred at the origin.

    Parameters
    ----------
    resolution : float
        Element edge h in m (x and z; rows in y are at most h thick).
    brain_half_thickness, csf_thickness : float
        h_b and h_c, m. The plates are one row of rigid skull elements, h thick.
    length_factor : float
        Slab length in x ≥ this many total thicknesses 2(h_b + h_c).
    n_z : int
        Elements in z (free faces).

    Returns
    -------
    HexMesh
        Regions ``white_matter`` (brain), ``csf``, ``skull`` (plates);
        ``voxel_size`` = h when every row is h thick, else None.
    """
    h = float(resolution)
    if not (np.isfinite(h) and 0 < h <= brain_half_thickness / 2):
        raise ParameterError(
            "resolution",
            resolution,
            f"0 < h <= {brain_half_thickness / 2 * 1e3:g} mm (half the brain half-thickness)",
            "the brain layer needs at least two elements on each side of the mid-plane",
        )
    if int(n_z) != n_z or n_z < 1:
        raise ParameterError("n_z", n_z, "an integer >= 1")
    half = _layer_edges([brain_half_thickness, csf_thickness, h], h)
    y = np.concatenate([-half[:0:-1], half])  # symmetric node rows
    n_b = int(np.ceil(brain_half_thickness / h - 1e-9))
    n_c = int(np.ceil(csf_thickness / h - 1e-9))
    rows = np.array(["skull"] + ["csf"] * n_c + [BRAIN_REGION] * (2 * n_b) + ["csf"] * n_c)
    rows = np.append(rows, "skull")
    n_x = int(np.ceil(length_factor * 2 * (brain_half_thickness + csf_thickness) / h - 1e-9))
    labels = np.zeros((n_x, len(rows), int(n_z)), np.int32)
    labels[:] = np.array([REGION_ID[r] for r in rows])[None, :, None]
    affine = np.diag([h, h, h, 1.0])
    affine[:3, 3] = [-0.5 * n_x * h, 0.0, -0.5 * n_z * h]
    mesh = voxels_to_mesh(labels, affine)
    nodes = mesh.nodes.copy()
    nodes[:, 1] = y[np.rint(nodes[:, 1] / h).astype(int)]  # row index → layered y
    uniform = bool(np.allclose(np.diff(y), h, rtol=1e-9))
    return HexMesh(
        nodes=nodes,
        elements=mesh.elements,
        region=mesh.region,
        skull_nodes=mesh.skull_nodes,
        voxel_size=h if uniform else None,
        cell_data=mesh.cell_data,
        image_to_head=mesh.image_to_head,
    )


def middle_third(mesh: HexMesh) -> np.ndarray:
    """Brain elements whose centroid lies in the middle third of the slab's length, (e,) bool."""
    cx = mesh.nodes[mesh.elements, 0].mean(axis=1)
    half = 0.5 * (mesh.nodes[:, 0].max() - mesh.nodes[:, 0].min())
    return (mesh.region == REGION_ID[BRAIN_REGION]) & (np.abs(cx) < half / 3.0)


def torsion_sphere_mesh(
    resolution: float,
    brain_radius: float = 0.07,
    csf_thickness: float = 0.01,
    smooth: bool = False,
) -> HexMesh:
    """Voxel sphere: brain ball, CSF shell, one voxel of rigid skull (origin at the centre).

    Parameters
    ----------
    resolution : float
        Voxel edge h in m, at most the CSF thickness.
    brain_radius, csf_thickness : float
        a and b − a, m.
    smooth : bool
        Move the brain/CSF and CSF/skull interface nodes onto the spheres r = a, b
        (:func:`headimpact.geometry.sphere_phantom`).

    Returns
    -------
    HexMesh
    """
    h = float(resolution)
    if not (np.isfinite(h) and 0 < h <= csf_thickness * (1 + 1e-9)):
        raise ParameterError(
            "resolution",
            resolution,
            f"0 < h <= {csf_thickness * 1e3:g} mm (the CSF thickness)",
            "a coarser voxel lets the brain touch the skull; use a finer resolution",
        )
    mesh = sphere_phantom(
        h, brain_radius, csf_thickness, h, brain_region=BRAIN_REGION, smooth=smooth, separate=True
    )
    brain_nodes = np.unique(mesh.elements[mesh.region == REGION_ID[BRAIN_REGION]])
    if np.any(mesh.skull_nodes[brain_nodes]):
        raise ParameterError(
            "resolution", resolution, "a voxel size that keeps CSF between brain and skull"
        )
    return mesh


def radial_layer(mesh: HexMesh, brain_radius: float, csf_thickness: float, rows: int) -> HexMesh:
    """The torsion sphere's brain with its CSF as ``rows`` radial rows out to the sphere r = b.

    The brain's surface nodes are moved towards r = a as far as its elements' quality floor
    lets them (:func:`headimpact.geometry.snap_to_ellipsoids`: 0.79 / 0.46 / 0.39 / 0.30 mm
    from it at most at 10 / 6 / 4 / 3 mm). Each surface node x (radius r) then stands a
    column of nodes along its radius, x̂ (r + k (b − r) / rows), k = 1 … rows, shared by the
    faces around it, so the layer fills the gap between the brain and the skull's sphere,
    and its rows are spheres but for the brain's own faceting. That is the exact problem's
    layer. The layer the head gets, :func:`headimpact.geometry.resolve_layer`, offsets the
    brain's faceted surface by the thickness instead. On the sphere its outer surface is
    then not r = b (72.6–81.5 mm at 6 mm voxels), and the twist must squeeze its CSF
    (``benchmarks/NOTES.md``, "The sphere's extruded layer squeezes"). The voxel CSF and
    skull are dropped: the outer sphere's nodes are the rigid skull.

    Parameters
    ----------
    mesh : HexMesh
        :func:`torsion_sphere_mesh`, its brain region ``BRAIN_REGION`` (smoothed or not).
    brain_radius, csf_thickness : float
        a and b − a, m.
    rows : int
        Elements through the layer, >= 1.

    Returns
    -------
    HexMesh
        The brain's elements first (their order and regions), then the layer's, face by
        face, row by row (region ``csf``); ``voxel_size`` None.
    """
    if int(rows) != rows or rows < 1:
        raise ParameterError("rows", rows, "an integer >= 1")
    rows = int(rows)
    brain = mesh.region == REGION_ID[BRAIN_REGION]
    a, b = float(brain_radius), float(brain_radius) + float(csf_thickness)
    faces = interface_faces(mesh.elements, brain, ~brain)  # right-hand normal out of the brain
    surf, local = np.unique(faces, return_inverse=True)
    local = local.reshape(faces.shape)
    used = np.unique(mesh.elements[brain])
    renum = np.full(mesh.n_nodes, -1, np.int64)
    renum[used] = np.arange(len(used))
    brain_el = renum[mesh.elements[brain]]
    on_surface = np.zeros(len(used), bool)
    on_surface[renum[surf]] = True
    X = snap_to_ellipsoids(mesh.nodes[used], brain_el, [(on_surface, np.full(3, a))])
    base = X[renum[surf]]
    r = np.linalg.norm(base, axis=1)
    if r.max() >= b:
        raise ParameterError("csf_thickness", csf_thickness, f"> {1e3 * (r.max() - a):.3g} mm",
                             "the brain reaches the skull's sphere")  # fmt: skip
    shells = [base * ((r + k * (b - r) / rows) / r)[:, None] for k in range(1, rows + 1)]
    n0, ns = len(used), len(surf)
    level = [renum[faces]] + [n0 + (k - 1) * ns + local for k in range(1, rows + 1)]
    layer = np.concatenate([np.concatenate([level[k], level[k + 1]], axis=1) for k in range(rows)])
    nodes = np.concatenate([X, *shells])
    elements = np.concatenate([brain_el, layer]).astype(np.int32)
    region = np.concatenate([mesh.region[brain], np.full(len(layer), REGION_ID["csf"])])
    skull = np.zeros(len(nodes), bool)
    skull[n0 + (rows - 1) * ns :] = True
    quality = corner_quality(nodes, elements)
    if quality.min() <= 0:
        raise ParameterError("mesh", f"an element with corner quality {quality.min():.3f}",
                             "a brain surface the radial rows can stand on")  # fmt: skip
    return HexMesh(nodes, elements, region.astype(np.int32), skull)
