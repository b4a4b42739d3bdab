"""Smoothed interfaces of a segmented head: the staircase faired, every region's volume kept.

Checked against what is known: a trilinear hexahedron's exact volume, the sphere a
voxel phantom stands for, and the head's own voxel volumes and element quality.
"""

import numpy as np
import pytest

from headimpact.errors import ConfigError
from headimpact.geometry import (
    build_head,
    hex_volumes,
    interface_faces,
    smooth_interfaces,
    sphere_phantom,
)
from headimpact.materials import head_variant, region_densities
from headimpact.regions import REGION_ID

RHO = region_densities(head_variant("he"))

UNIT_CUBE = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    float,
)


def test_hex_volume_is_exact_for_a_trilinear_element_and_its_gradient_is_right():
    # corner 6 lifted by d: z = ζ (1 + d ξ η), so V = ∫ (1 + d ξ η) = 1 + d / 4
    d = 0.3
    x = UNIT_CUBE.copy()
    x[6, 2] += d
    elements = np.arange(8)[None]
    assert hex_volumes(x, elements)[0] == pytest.approx(1 + d / 4, rel=1e-12)
    rng = np.random.default_rng(0)
    x = UNIT_CUBE + 0.1 * rng.standard_normal((8, 3))
    _, grad = hex_volumes(x, elements, gradient=True)
    eps, fd = 1e-6, np.zeros((8, 3))
    for a in range(8):
        for i in range(3):
            xp, xm = x.copy(), x.copy()
            xp[a, i] += eps
            xm[a, i] -= eps
            fd[a, i] = (hex_volumes(xp, elements)[0] - hex_volumes(xm, elements)[0]) / (2 * eps)
    np.testing.assert_allclose(grad[0], fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("h_mm", [10.0, 6.0])
def test_smoothing_brings_a_voxel_sphere_near_its_sphere_and_keeps_its_volume(h_mm):
    h, a = h_mm * 1e-3, 0.07
    mesh = sphere_phantom(h, a, 0.01, h, brain_region="white_matter", separate=True)
    classes = np.where(
        mesh.region == REGION_ID["csf"], 1, np.where(mesh.region == REGION_ID["skull"], 2, 0)
    )
    nodes = smooth_interfaces(mesh.nodes, mesh.elements, classes, [(0, 1), (1, 2)], h,
                              parts=mesh.region, guarded=classes < 2)  # fmt: skip
    surface = np.unique(interface_faces(mesh.elements, classes == 0, classes == 1))

    def distance(x):
        return np.mean(np.abs(np.linalg.norm(x[surface], axis=1) - a)) / h

    # the staircase is 0.38 h from the sphere on average; faired, less than half that
    # (0.15 h at 10 mm, 0.13 h at 6 mm; nodes moved onto the sphere itself: 0.08 h)
    assert distance(mesh.nodes) > 0.35
    assert distance(nodes) < 0.18
    for region in np.unique(mesh.region):
        k = mesh.region == region
        v0, v1 = hex_volumes(mesh.nodes, mesh.elements[k]), hex_volumes(nodes, mesh.elements[k])
        assert v1.sum() == pytest.approx(v0.sum(), rel=1e-3)
        assert np.all(v1 > 0)


@pytest.fixture(scope="module")
def heads():
    return (build_head(resolution_mm=6.0, densities=RHO),
            build_head(resolution_mm=6.0, densities=RHO, smooth=True))  # fmt: skip


def test_smoothed_head_keeps_every_region_volume_and_the_element_quality(heads):
    voxels, smoothed = heads
    m0, m1 = voxels.mesh, smoothed.mesh
    np.testing.assert_array_equal(m0.elements, m1.elements)
    assert m1.voxel_size is None and smoothed.parameters["smooth"] is True
    report = smoothed.parameters["smoothing"]
    v0 = np.bincount(m0.region, hex_volumes(m0.nodes, m0.elements))
    v1 = np.bincount(m1.region, hex_volumes(m1.nodes, m1.elements))
    present = v0 > 0
    change = np.abs(v1[present] / v0[present] - 1)
    assert change.max() < 0.01 and report["max_region_volume_change"] == pytest.approx(change.max())
    assert report["min_scaled_jacobian"] >= 0.2
    # the region table gives the smoothed volumes
    table = {r["name"]: r["volume_m3"] for r in smoothed.region_table()}
    assert table["grey_matter"] == pytest.approx(v1[REGION_ID["grey_matter"]], rel=1e-12)
    # what moved: nodes of the brain-CSF and CSF-dura interfaces only, a quarter h on average
    moved = np.linalg.norm(m1.nodes - m0.nodes, axis=1) > 0
    assert report["nodes_moved"] == moved.sum() > 1000 and 0.15 < report["mean_move_h"] < 0.5
    on = np.zeros(m0.n_nodes, bool)
    csf = m0.region == REGION_ID["csf"]
    on[m0.elements[csf].ravel()] = True
    assert not np.any(moved & ~on)  # every moved node touches the CSF
    assert not np.any(moved & m0.skull_nodes)


def test_smoothing_is_a_head_key_and_the_phantom_refuses_it():
    from headimpact.study import load_config
    from headimpact.study.plan._head import build_head_for

    config = load_config("tiny")
    config["head"]["smooth_interfaces"] = True
    with pytest.raises(ConfigError, match="smooth_interfaces"):
        build_head_for(config["head"], RHO)
    head = load_config("paper-single-axis")["head"]
    head.update(resolution_mm=10.0, gyral_sulcal_pairs=0, smooth_interfaces=True)
    built = build_head_for(head, RHO)
    assert built.info["smoothing"]["max_region_volume_change"] < 0.01
