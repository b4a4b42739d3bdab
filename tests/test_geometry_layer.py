"""The CSF layer resolved across its thickness (issue #17 §1): geometry, the head, the slab."""

from __future__ import annotations

import numpy as np
import pytest

from headimpact.errors import InputError, ParameterError
from headimpact.geometry import REGION_ID, resolve_layer, shell_within, voxels_to_mesh
from headimpact.geometry._layer import MIN_SCALED_JACOBIAN, _scaled_jacobian
from headimpact.study.finalise import voxel_volumes
from headimpact.verify._bodies import shear_slab_mesh

CSF, BRAIN, SKULL = REGION_ID["csf"], REGION_ID["white_matter"], REGION_ID["skull"]


def _resolve(mesh, t, rows, outer=("skull",)):
    return resolve_layer(mesh, mesh.region == CSF, t, rows, outer=outer)


@pytest.mark.parametrize("rows", [1, 3, 8])
def test_slab_layer_has_its_thickness_in_equal_rows(rows):
    """6 mm slab (one CSF voxel row each side): the layer becomes `rows` exact rows of 6 mm."""
    mesh = shear_slab_mesh(0.006)
    out, rep, index = _resolve(mesh, 0.006, rows)
    csf = out.region == CSF
    assert rep.rows == rows and rep.kept == 0 and rep.pinned_nodes == 0
    assert np.count_nonzero(csf) == rows * np.count_nonzero(mesh.region == CSF)
    y = np.unique(np.round(out.nodes[np.unique(out.elements[csf]), 1], 9))
    expected = 0.030 + 0.006 * np.arange(rows + 1) / rows
    np.testing.assert_allclose(y[y > 0], expected, atol=1e-12)
    np.testing.assert_allclose(_scaled_jacobian(out.nodes[out.elements]), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        voxel_volumes(out)[csf].sum(), voxel_volumes(mesh)[mesh.region == CSF].sum()
    )
    # the plates' side of the layer moves with the skull, the brain's does not
    brain_nodes = np.unique(out.elements[out.region == BRAIN])
    assert not out.skull_nodes[brain_nodes].any()
    top = np.isclose(np.abs(out.nodes[:, 1]), 0.036) & np.isin(
        np.arange(out.n_nodes), out.elements[csf]
    )
    assert out.skull_nodes[top].all()
    # kept elements first, in order
    kept = index >= 0
    np.testing.assert_array_equal(out.elements.shape[0], kept.sum() + rep.elements)
    np.testing.assert_array_equal(
        out.region[index[kept]], np.where(mesh.region == SKULL, SKULL, mesh.region)[kept]
    )


def _block(labels):
    return voxels_to_mesh(np.asarray(labels, np.int32), np.diag([0.004, 0.004, 0.004, 1.0]))


def _boxed(core):
    """`core` (brain 1 / csf 0) padded with one CSF voxel and one skull voxel all round."""
    core = np.asarray(core)
    vol = np.full(np.array(core.shape) + 4, SKULL)
    vol[1:-1, 1:-1, 1:-1] = CSF
    vol[2:-2, 2:-2, 2:-2] = np.where(core > 0, BRAIN, CSF)
    return _block(vol)


def test_non_manifold_edge_gets_one_column_per_sheet():
    """Two brain rows meeting along an edge: its inner nodes carry one column per CSF sheet.

    Where the CSF wraps round the edge's ends the two sheets join and the offsets
    cancel, so the four notch voxels there stay voxels; every extruded element passes.
    """
    from headimpact.geometry._layer import _extrusion

    core = np.zeros((2, 5, 2), int)
    core[0, :, 0] = core[1, :, 1] = 1
    mesh = _boxed(core)
    out, rep, _ = _resolve(mesh, 0.002, 2)
    assert rep.kept == 4 and rep.min_scaled_jacobian >= MIN_SCALED_JACOBIAN
    layer = mesh.region == CSF
    layer, faces, _, col, base, _, _ = _extrusion(mesh, layer, mesh.region == SKULL, 0.002, 2)
    edge = np.isclose(mesh.nodes[:, 0], 0.012) & np.isclose(mesh.nodes[:, 2], 0.012)
    inner_edge = np.flatnonzero(edge & (mesh.nodes[:, 1] > 0.0085) & (mesh.nodes[:, 1] < 0.0235))
    assert len(inner_edge) == 3
    for node in inner_edge:
        assert np.count_nonzero(base == node) == 2  # two sheets, two columns
    assert len(base) > len(np.unique(base))


def test_a_pit_narrower_than_twice_the_layer_is_filled_and_covered():
    """A one-voxel pit in a brain block, layer 3 mm over 4 mm voxels: offsetting both walls
    would put the rigid outer row inside the pit, so the pit's CSF voxel stays a voxel
    (a plug) and the layer runs over it; every extruded element passes the floor."""
    core = np.ones((3, 3, 2), int)
    core[1, 1, 1] = 0  # the pit opens upwards (+z)
    mesh = _boxed(core)
    out, rep, index = _resolve(mesh, 0.003, 3)
    assert rep.kept == 1 and rep.min_scaled_jacobian >= MIN_SCALED_JACOBIAN - 1e-12
    plug = index[(mesh.region == CSF) & (index >= 0)]
    assert len(plug) == 1 and out.region[plug[0]] == CSF
    plug_nodes = out.elements[plug[0]]
    assert not out.skull_nodes[plug_nodes].any()  # it moves with the brain ...
    top = plug_nodes[np.argsort(out.nodes[plug_nodes, 2])[-4:]]
    extruded = out.elements[len(out.elements) - rep.elements :]
    assert np.any(np.all(np.isin(extruded[:, :4], top), axis=1))  # ... under the layer
    x = out.nodes[out.elements[out.region == CSF]]
    assert np.all(_scaled_jacobian(x) >= MIN_SCALED_JACOBIAN - 1e-12)


def test_shell_within_grows_by_node_sharing():
    mesh = shear_slab_mesh(0.003)  # two CSF rows a side
    csf, skull = mesh.region == CSF, mesh.region == SKULL
    one, two = shell_within(mesh, csf, skull, 1), shell_within(mesh, csf, skull, 2)
    assert 0 < one.sum() < two.sum() == csf.sum()
    with pytest.raises(ParameterError, match="depth"):
        shell_within(mesh, csf, skull, 0)


def test_bad_layer_input_is_refused():
    mesh = shear_slab_mesh(0.006)
    with pytest.raises(ParameterError, match="rows"):
        _resolve(mesh, 0.006, 0)
    with pytest.raises(ParameterError, match="thickness"):
        _resolve(mesh, -1.0, 2)
    with pytest.raises(InputError, match="mask"):
        resolve_layer(mesh, np.ones(3, bool), 0.006, 2)
    with pytest.raises(InputError, match="shares no face"):
        resolve_layer(mesh, np.zeros(mesh.n_elements, bool), 0.006, 2)


def test_builtin_head_with_a_resolved_csf_layer():
    """8 mm head, 3 rows: 3 mm of CSF, dura folded into the skull, brain free of the skull."""
    from headimpact.geometry import build_head
    from headimpact.materials import head_variant, region_densities

    dens = region_densities(head_variant("he"))
    voxels = build_head(resolution_mm=8.0, densities=dens, n_pairs=10)
    head = build_head(resolution_mm=8.0, densities=dens, n_pairs=10, csf_rows=3)
    layer = head.parameters["csf_layer"]
    m = head.mesh
    assert layer["rows"] == 3 and layer["thickness_m"] == 0.003
    assert layer["min_scaled_jacobian"] >= MIN_SCALED_JACOBIAN - 1e-12
    assert layer["kept"] < 0.15 * (layer["replaced"] + layer["kept"])  # measured 8-9 % at 3-6 mm
    assert not np.any(m.region == REGION_ID["dura"])
    assert m.voxel_size is None
    # gyral-sulcal pairs follow their elements
    np.testing.assert_array_equal(m.region[head.pairs.gyral], REGION_ID["grey_matter"])
    np.testing.assert_array_equal(
        m.cell_data["ijk"][head.pairs.gyral], voxels.mesh.cell_data["ijk"][voxels.pairs.gyral]
    )
    # the voxel head ties brain-surface nodes to the dura across one-voxel CSF; resolved, none
    brain = np.isin(
        m.region, [REGION_ID[r] for r in ("grey_matter", "white_matter", "cerebellar_grey")]
    )
    assert not m.skull_nodes[np.unique(m.elements[brain])].any()
    vb = np.isin(
        voxels.mesh.region,
        [REGION_ID[r] for r in ("grey_matter", "white_matter", "cerebellar_grey")],
    )
    dura_nodes = np.unique(voxels.mesh.elements[voxels.mesh.region == REGION_ID["dura"]])
    assert np.isin(np.unique(voxels.mesh.elements[vb]), dura_nodes).sum() > 100
    # every brain element and its volume is kept
    assert np.count_nonzero(brain) == np.count_nonzero(vb)
    vol = voxel_volumes(m)
    assert np.all(vol[m.region != SKULL] > 0)


def test_a_shortened_column_records_its_thickness_ratio():
    """An L-shaped brain (a concave staircase corner) under a layer as thick as a voxel: the
    quality floor shortens the columns at the corner; `anatomical` marks each extruded element
    with its face's normal extent over t, and the report's mean thickness is below t."""
    core = np.zeros((3, 3, 2), int)
    core[:, 0] = core[0, :] = 1  # an L in x-y, two voxels high: a concave edge along z
    mesh = _boxed(core)
    plain, rep0, _ = _resolve(mesh, 0.004, 2)
    out, rep, index = resolve_layer(mesh, mesh.region == CSF, 0.004, 2, outer=("skull",),
                                    anatomical=True)  # fmt: skip
    assert "layer_scale" not in plain.cell_data and not rep0.anatomical
    s = out.cell_data["layer_scale"]
    assert np.all(s <= 1 + 1e-9)
    np.testing.assert_array_equal(s[: out.n_elements - rep.elements], 1.0)
    extruded = s[out.n_elements - rep.elements :]
    assert extruded.min() < 0.9  # the corner's columns were shortened (measured 0.8^k)
    assert rep.mean_thickness_m < 0.004 * (1 - 1e-3) and rep.anatomical
    assert rep.mean_thickness_m == pytest.approx(rep0.mean_thickness_m)
    # the ratio is the first row's normal extent (on the surface face) over t / rows, and
    # every row of a face has its face's ratio
    E = out.elements[-rep.elements :][: rep.faces]
    x = out.nodes[E]
    n = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    extent = np.einsum("eci,ei->e", x[:, 4:] - x[:, :4], n) / 4
    np.testing.assert_allclose(extent / (0.004 / 2), extruded[: rep.faces], rtol=1e-9)
    np.testing.assert_array_equal(extruded.reshape(2, -1), np.tile(extruded[: rep.faces], (2, 1)))


def test_the_faired_head_layer_keeps_quality_volumes_and_a_free_brain():
    """8 mm head, 4 rows, csf_layer_shape = "faired": the layer's inner surface is faired
    (every brain region's volume kept within 1 %), its columns stand along the smoothed
    normals, every deformable element keeps a scaled Jacobian >= the floor, few layer voxels
    stay voxels (measured 282 of 2108 at 6 mm, as the offset layer's 300), and no brain node
    moves with the skull."""
    from headimpact.geometry import build_head, hex_volumes
    from headimpact.materials import head_variant, region_densities

    dens = region_densities(head_variant("he"))
    offset = build_head(resolution_mm=8.0, densities=dens, n_pairs=10, csf_rows=4)
    head = build_head(resolution_mm=8.0, densities=dens, n_pairs=10, csf_rows=4,
                      csf_layer_shape="faired")  # fmt: skip
    layer, m = head.parameters["csf_layer"], head.mesh
    assert layer["fair"] and not offset.parameters["csf_layer"]["fair"]
    assert layer["kept"] < 0.2 * (layer["replaced"] + layer["kept"])
    deformable = m.region != SKULL
    assert _scaled_jacobian(m.nodes[m.elements[deformable]]).min() >= MIN_SCALED_JACOBIAN - 1e-9
    brain = np.isin(m.region, [REGION_ID[r] for r in ("grey_matter", "white_matter")])
    assert not m.skull_nodes[np.unique(m.elements[brain])].any()
    o = offset.mesh
    for name in ("grey_matter", "white_matter"):
        r = REGION_ID[name]
        v_fair = hex_volumes(m.nodes, m.elements[m.region == r]).sum()
        v_off = hex_volumes(o.nodes, o.elements[o.region == r]).sum()
        assert v_fair == pytest.approx(v_off, rel=0.01)
    brain_o = np.isin(o.region, [REGION_ID[r] for r in ("grey_matter", "white_matter")])
    moved = np.linalg.norm(m.nodes[m.elements[brain]] - o.nodes[o.elements[brain_o]], axis=2)
    assert moved.max() > 1e-3  # the brain's surface was faired (by up to 0.6 h)
    for kw, word in (
        ({"csf_layer_shape": "smooth"}, "csf_layer_shape"),
        ({"csf_layer_shape": "faired", "csf_rows": 0}, "csf_layer_shape"),
    ):
        with pytest.raises(ParameterError, match=word):
            build_head(resolution_mm=8.0, densities=dens, n_pairs=10, **{"csf_rows": 4, **kw})
