"""Build the study's head from its ``[head]`` section, or read a matching head file back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from headimpact import __version__
from headimpact.errors import ConfigError
from headimpact.study._head import HEAD_FILE, Head, mesh_digest, read_head

__all__ = ["build_head_for", "study_head"]


def study_head(head_config: dict, out: Path, densities: dict[str, float]):
    """The head of ``[head]``: read from ``out/head.npz`` when it matches, else built.

    ``densities`` (region -> kg/m³) place the origin; the file is keyed on them too.
    Nothing is written here (execution saves the head).

    Returns
    -------
    (head, digest, expect)
        The :class:`~headimpact.study._head.Head`, its mesh digest and the header
        entries the head file is keyed on.
    """
    expect = {"head": head_config, "densities": densities, "version": __version__}
    found = read_head(Path(out) / HEAD_FILE, expect)
    if found is not None:
        digest, head = found
        return head, digest, expect
    head = build_head_for(head_config, densities)
    return head, mesh_digest(head.mesh), expect


def build_head_for(head: dict, densities: dict[str, float]) -> Head:
    """Build the mesh described by the ``[head]`` section.

    ``densities`` (region -> kg/m³, :func:`head_densities`) place the origin of a
    segmented head at its centre of mass; the phantom is centred on its sphere.
    """
    if head["csf_layer_shape"] != "offset" and not head["csf_layer_rows"]:
        raise ConfigError(
            f"invalid head.csf_layer_shape = {head['csf_layer_shape']!r}: it shapes a resolved "
            "CSF layer; set head.csf_layer_rows = N > 0 (4-8 rows resolve its shear wave), or "
            "leave the shape at 'offset'"
        )
    if head["source"] == "phantom":
        from headimpact.geometry import sphere_phantom

        if head["membrane_stiffness"] != "as-meshed":
            raise ConfigError(
                f"invalid head.membrane_stiffness = {head['membrane_stiffness']!r}: the phantom "
                "has no falx or tentorium; use it with source = 'builtin' or 'file'"
            )
        if head["csf_layer_rows"]:
            raise ConfigError(
                f"invalid head.csf_layer_rows = {head['csf_layer_rows']}: the phantom has no "
                "anatomical CSF layer; use it with source = 'builtin' or 'file', or set 0"
            )
        if head["smooth_interfaces"]:
            raise ConfigError(
                "invalid head.smooth_interfaces = true: the phantom's interfaces are "
                "spheres (`headimpact verify torsion-sphere --smooth` snaps onto them); use it "
                "with source = 'builtin' or 'file', or set false"
            )

        mesh = sphere_phantom(
            voxel_size=head["resolution_mm"] * 1e-3, brain_radius=head["phantom_radius_mm"] * 1e-3
        )
        pairs = _phantom_pairs(mesh, head["gyral_sulcal_pairs"], head["seed"])
        return Head(
            mesh,
            pairs,
            {"source": "synthetic sphere phantom", "radius_mm": head["phantom_radius_mm"]},
        )
    from headimpact.geometry import build_head

    model = build_head(
        head["segmentation"] or None,
        resolution_mm=head["resolution_mm"],
        mapping=head["mapping"] or None,
        densities=densities,
        seed=head["seed"],
        n_pairs=max(head["gyral_sulcal_pairs"], 1),
        csf_rows=head["csf_layer_rows"],
        csf_anatomical=bool(head["csf_layer_rows"]) and head["csf_layer_thickness"] == "anatomical",
        csf_layer_shape=head["csf_layer_shape"],
        smooth=head["smooth_interfaces"],
    )
    p = model.pairs
    pairs = np.stack([np.asarray(p.gyral), np.asarray(p.sulcal)], axis=1).astype(np.int64)
    pairs = pairs[: head["gyral_sulcal_pairs"]]
    return Head(
        model.mesh,
        pairs,
        {"source": model.source, "report": model.report, "unknown_labels": model.unknown_labels,
         **{k: model.parameters[k] for k in ("csf_layer", "smoothing") if k in model.parameters}},
    )  # fmt: skip


def _phantom_pairs(mesh, n: int, seed: int) -> np.ndarray:
    """Stand-in pairs on a phantom (no gyri): outer vs inner grey-matter elements.

    The phantom has no cortex folding, so these pairs only exercise the
    gyral–sulcal pipeline in tests; they carry no anatomical meaning.
    """
    from headimpact.regions import REGION_ID

    brain = np.flatnonzero(
        np.isin(mesh.region, [REGION_ID["grey_matter"], REGION_ID["white_matter"]])
    )
    if n == 0 or len(brain) < 2:
        return np.zeros((0, 2), np.int64)
    c = mesh.nodes[mesh.elements[brain]].mean(axis=1)
    r = np.linalg.norm(c, axis=1)
    # stable: the sphere's voxels tie in r, and numpy's default (SIMD on AVX-512) sort
    # orders ties differently on different CPUs
    outer = brain[np.argsort(-r, kind="stable")]
    inner = brain[np.argsort(r, kind="stable")]
    rng = np.random.default_rng(seed)
    k = min(n, len(brain) // 2)
    pick = np.sort(rng.choice(len(brain) // 2, size=k, replace=False))
    return np.stack([outer[pick], inner[pick]], axis=1).astype(np.int64)
