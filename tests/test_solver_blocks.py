"""A mesh in two gradient blocks: its cubes on the uniform path, the rest per element (issue 18).

The split must not change the answer: against the same mesh with every element on
the per-element path (the path every non-voxel mesh took before), the fields and
the history agree to rounding, for each one-point element, in float32 and float64.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import headimpact.solver._model as model_module
from headimpact.errors import CheckpointError
from headimpact.geometry import REGION_ID, HexMesh, voxels_to_mesh
from headimpact.materials import head_variant
from headimpact.solver import ELEMENTS, Solver


class Spin:
    """ω(t) = ω0 sin²(πt/T) about y for t < T, then constant (head frame)."""

    duration = 0.008

    def angular_velocity(self, t):
        T = 0.004
        return 25.0 * jnp.where(t < T, jnp.sin(jnp.pi * t / T) ** 2, 1.0) * jnp.array([0, 1, 0])


def _mixed_head(h=0.01):
    """A skull-boxed brain block of 7³ voxels whose nodes in one octant are moved (not cubes)."""
    vol = np.full((9, 9, 9), REGION_ID["white_matter"], np.int32)
    vol[3:6, 3:6, 3:6] = REGION_ID["grey_matter"]
    vol[[0, -1], :, :] = vol[:, [0, -1], :] = vol[:, :, [0, -1]] = REGION_ID["skull"]
    mesh = voxels_to_mesh(vol, np.diag([h, h, h, 1.0]))
    X = mesh.nodes.copy()
    corner = np.all(X > X.min(0) + 4.5 * h, axis=1) & ~mesh.skull_nodes
    rng = np.random.default_rng(3)
    X[corner] += 0.15 * h * rng.uniform(-1, 1, (corner.sum(), 3))
    return HexMesh(X, mesh.elements, mesh.region, mesh.skull_nodes), X.mean(axis=0)


def _all_per_element(monkeypatch):
    monkeypatch.setattr(model_module, "_blocks", lambda el, Bf, gid: (np.arange(len(gid)), 0))


def _run(mesh, centre, dtype, element):
    mats = head_variant("mullins")
    solver = Solver(mesh, mats, Spin(), dtype=dtype, center=centre, element=element)
    state, hist = solver.advance(solver.init(), 0.006)
    return solver, state, hist


@pytest.mark.parametrize("element", sorted(ELEMENTS))
def test_split_mesh_gives_the_per_element_answer(dtype, element, monkeypatch):
    """hex8-sri too: its 8 points per element are cut and joined point by point."""
    if dtype == "float64" and element != "c3d8r":
        pytest.skip(f"{element}: float32, the production precision (the suite's time)")
    mesh, centre = _mixed_head()
    split, s_state, s_hist = _run(mesh, centre, dtype, element)
    n_u = split.info()["uniform_elements"]
    assert 0 < n_u < split.n_elements  # the octant is off the uniform path, the rest on it
    assert {g.block for g in split.model.groups} == {0, 1}
    _all_per_element(monkeypatch)
    whole, w_state, w_hist = _run(mesh, centre, dtype, element)
    assert whole.info()["uniform_elements"] == 0
    assert whole.dt == pytest.approx(split.dt, rel=1e-6)
    f64 = dtype == "float64"
    tol = 1e-11 if f64 else 1e-4  # float32: ≈ 10³ ε, the rounding a few thousand steps keep
    a, b = split.cycle_fields(s_state), whole.cycle_fields(w_state)
    for key in ("cmps", "cmpsr", "mps", "eta", "wdev_max"):
        scale = np.nanmax(np.abs(b[key]))
        # float32's strain rate is itself 2e-3 of its maximum off the float64 one (measured
        # on this mesh, either path): the two paths round differently within that
        t = 5e-3 if key == "cmpsr" and not f64 else tol
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=t * scale, err_msg=key)
    assert np.nanmax(b["cmps"]) > 1e-3  # a strained brain, not a trivial agreement
    for key in ("mps95", "internal", "kinetic", "hourglass", "damage_dissipated"):
        scale = np.max(np.abs(w_hist[key]))
        np.testing.assert_allclose(s_hist[key], w_hist[key], rtol=0, atol=10 * tol * scale,
                                   err_msg=key)  # fmt: skip
    # the nodal force once (its compilation is most of this test's time); float32's nodal
    # force is the rounding of the pressure (K / μ ≈ 10⁵)
    if f64 and element == "c3d8r":
        f_s, f_w = split.internal_force(s_state), whole.internal_force(w_state)
        np.testing.assert_allclose(f_s, f_w, rtol=0, atol=1e-9 * np.abs(f_w).max())


def test_voxel_mesh_is_one_uniform_block():
    mesh, centre = _mixed_head()
    vox = HexMesh(np.round(mesh.nodes / 0.01) * 0.01, mesh.elements, mesh.region, mesh.skull_nodes)
    solver = Solver(vox, head_variant("he"), Spin(), center=centre)
    assert solver.model.uniform and solver.info()["uniform_elements"] == solver.n_elements
    assert {g.block for g in solver.model.groups} == {0}


def test_a_state_in_another_element_order_is_refused(monkeypatch):
    """A checkpoint of the per-element order (an older version) is not read into a split model."""
    mesh, centre = _mixed_head()
    split, state, _ = _run(mesh, centre, "float32", "c3d8r")
    again = split.state_from_dict(split.state_to_dict(state))
    for key, value in split.state_to_dict(state).items():
        np.testing.assert_array_equal(value, split.state_to_dict(again)[key])
    legacy = {k: v for k, v in split.state_to_dict(state).items() if k != "element_order_sha256"}
    with pytest.raises(CheckpointError, match="element order"):
        split.state_from_dict(legacy)
    _all_per_element(monkeypatch)
    whole, w_state, _ = _run(mesh, centre, "float32", "c3d8r")
    with pytest.raises(CheckpointError, match="element order"):
        split.state_from_dict(whole.state_to_dict(w_state))
    # a model that is not split reads a state without the digest (written before it existed)
    w_legacy = {k: v for k, v in whole.state_to_dict(w_state).items()
                if k != "element_order_sha256"}  # fmt: skip
    whole.state_from_dict(w_legacy)
