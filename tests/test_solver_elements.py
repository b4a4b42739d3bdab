"""The element layer: registry, exactness in bending, energy-consistent forces, C3D8R regression."""

from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from headimpact.errors import ParameterError
from headimpact.geometry import REGION_ID, HexMesh, voxels_to_mesh
from headimpact.materials import NeoHooke, OgdenRoxburgh
from headimpact.solver import ELEMENTS, Solver, make_element
from headimpact.solver.elements import (
    C3D8R,
    HOURGLASS_BASE,
    SRI,
    STABILISATIONS,
    XI,
    Element,
    PhysicalHex,
    Reference,
    hourglass_vectors,
    reference_geometry,
)
from headimpact.solver.elements._physical import centre_parallelepiped, stabilisation_stiffness
from headimpact.study._schema import ELEMENT_NAMES

DATA = Path(__file__).parent / "data"


def block(shape, h=0.01):
    vol = np.full(shape, REGION_ID["white_matter"], dtype=np.int32)
    return voxels_to_mesh(vol, np.diag([h, h, h, 1.0]))


def test_registry_and_schema_agree_and_bad_names_are_refused():
    assert set(ELEMENT_NAMES) == set(ELEMENTS) == {"c3d8r", "hex8-as", "hex8-sri"}
    assert make_element("c3d8r", hourglass=0.2).hourglass == 0.2
    with pytest.raises(ParameterError, match="one of"):
        make_element("c3d20")
    with pytest.raises(ParameterError, match="option"):
        make_element("hex8-sri", hourglass=0.1)  # a κ belongs to c3d8r only
    with pytest.raises(TypeError, match="hourglass"):  # κ is the element's: C3D8R(hourglass=κ)
        Solver(block((2, 2, 2)), {"white_matter": NeoHooke(1e3, 1e4, 1e3)}, hourglass=0.1)
    with pytest.raises(ParameterError, match="hourglass"):
        C3D8R(hourglass=-0.1)


@pytest.mark.parametrize(
    ("element", "same", "kind"),
    [(SRI(), "hex8-sri", "none"), (PhysicalHex(), "hex8-as", "physical"),
     (C3D8R(), "c3d8r", "artificial"),
     (C3D8R(hourglass=0.05), make_element("c3d8r", hourglass=0.05), "artificial")],
)  # fmt: skip
def test_an_element_instance_is_an_element_and_runs_as_its_name_does(element, same, kind):
    """``Solver(element=SRI())`` is the solver of ``element="hex8-sri"``: same step, same forces."""
    assert isinstance(element, Element)
    assert element.stabilisation == kind in STABILISATIONS
    mesh = block((2, 2, 2))
    mat = {"white_matter": NeoHooke(mu=1.0e3, bulk=1.0e4, density=1000.0)}
    u0 = 1e-3 * np.random.default_rng(1).standard_normal(mesh.nodes.shape)
    a, b = (Solver(mesh, mat, dtype="float64", element=e, power_iterations=5)
            for e in (element, same))  # fmt: skip
    assert a.element == b.element and a.info()["element"] == b.info()["element"]
    assert a.info()["stabilisation"] == b.info()["stabilisation"] == kind
    assert a.dt == b.dt and a.dt_critical == b.dt_critical
    f = a.internal_force(a.init(u0=u0))
    np.testing.assert_array_equal(f, b.internal_force(b.init(u0=u0)))
    assert np.abs(f).max() > 0


@pytest.mark.parametrize("K_over_mu", [1.0, 9.67, 2.3e5])
def test_physical_stabilisation_is_exact_in_pure_bending(K_over_mu):
    """A 4:2:1 box under the exact pure-bending field stores exactly E κ² I / 2 per length.

    Nodal values of u = (−κxy, κ/2 (x² + ν(y² − z²)), κνyz): no mean strain, all energy
    in the bending (h₃, x) and Poisson (h₁, z) hourglass modes. Exact for any ν, the
    incompressible limit included (the enhanced modes take the lateral contraction).
    """
    a, b, c, mu, kap = 0.02, 0.01, 0.005, 1000.0, 1e-3
    K = K_over_mu * mu
    X = XI * np.array([a, b, c])
    Kh = stabilisation_stiffness(X[None], np.array([K]), np.array([mu]))[0]
    E, nu = 9 * K * mu / (3 * K + mu), (3 * K - 2 * mu) / (2 * (3 * K + mu))
    x, y, z = X.T
    u = np.stack([-kap * x * y, kap / 2 * (x**2 + nu * (y**2 - z**2)), kap * nu * y * z], 1)
    q = (HOURGLASS_BASE.T @ u).reshape(-1)  # γ = h for a box
    exact = 0.5 * E * kap**2 * (8 * a * b * c) * b**2 / 3
    assert 0.5 * q @ Kh @ q == pytest.approx(exact, rel=1e-9)
    # The FB stiffness form with its κ = 0.1, k = κ μ V (B:B)/8 in every mode, misses it: on
    # this box 2.1–2.8× too stiff overall (its k follows the short side c, the x-bending
    # does not), and 5.8–10× too soft in the Poisson mode (h₁, z). (An old comment here said
    # "20× too soft", which no measure of this box gives.)
    B, V = reference_geometry(X[None])
    k_fb = 0.1 * mu * V[0] * np.sum(B[0] * B[0]) / 8.0
    assert exact / (0.5 * k_fb * q @ q) < 0.5
    assert Kh[2, 2] / k_fb > 5.0  # index 3 α + i: mode h₁ (ηζ), direction z
    assert np.allclose(Kh, Kh.T, rtol=0, atol=1e-9 * np.abs(Kh).max())
    assert np.linalg.eigvalsh(Kh).min() > 0  # every hourglass mode is stabilised


def test_physical_bending_block_does_not_lock_as_k_grows():
    X = XI * np.array([0.02, 0.01, 0.005])
    blocks = [stabilisation_stiffness(X[None], np.array([r * 1e3]), np.array([1e3]))[0]
              for r in (1e4, 1e8)]  # fmt: skip
    top = [np.linalg.eigvalsh(Kh).max() for Kh in blocks]
    assert top[1] == pytest.approx(top[0], rel=1e-3)  # bounded as K/μ → ∞ (no locking)


def test_physical_stabilisation_of_a_distorted_element_does_not_lock():
    """A resolved CSF row, 6 × 6 × 0.75 mm, its outer face 12 % smaller (extruded from a
    curved surface): not a parallelepiped. K_hg on the shape itself grew with K (×10⁵ from
    K/μ = 10² to 10⁸: 3.6 → 4.8e5 N/m): the nearly incompressible CSF locked the layer, and
    the smoothed torsion sphere read 17× its exact strain. On the element's centre
    parallelepiped it is bounded, and a parallelepiped keeps its own."""
    X = XI * np.array([0.003, 0.003, 0.000375])
    X[X[:, 2] > 0, :2] *= 0.88
    top = [np.linalg.eigvalsh(stabilisation_stiffness(X[None], np.array([r * 1e3]),
                                                      np.array([1e3]))[0]).max()
           for r in (1e2, 1e8)]  # fmt: skip
    assert top[1] < 1.1 * top[0]
    assert np.abs(centre_parallelepiped(X[None])[0] - X).max() > 1e-5  # it was distorted
    sheared = (XI * np.array([0.003, 0.002, 0.001])) @ np.array([[1, 0.3, 0.1], [0, 1, 0.2],
                                                                [0, 0, 1.0]]).T  # fmt: skip
    np.testing.assert_allclose(centre_parallelepiped(sheared[None])[0], sheared, rtol=0,
                               atol=1e-15)  # fmt: skip


@pytest.mark.parametrize("element", ["hex8-sri", "hex8-as", "c3d8r"])
def test_nodal_forces_are_the_gradient_of_the_stored_energy(element):
    """f = ∂(W_int + W_stab)/∂u by central differences, at ~10 % strain."""
    mesh = block((2, 2, 2))
    mat = NeoHooke(mu=1.0e3, bulk=1.0e4, density=1000.0)
    s = Solver(mesh, {"white_matter": mat}, dtype="float64", element=element,
               bulk_viscosity=(0.0, 0.0), power_iterations=5)  # fmt: skip
    rng = np.random.default_rng(4)
    amp = 1e-3
    u = amp * rng.standard_normal(mesh.nodes.shape)

    def energy(x):
        rec = s.run_chunk(s.init(u0=x), 0, s.dt)[1]
        return float(rec["internal"]) + float(rec["hourglass"])

    f = s.internal_force(s.init(u0=u)._replace(v=jnp.zeros((3, mesh.n_nodes))))
    for i, j in ((13, 0), (4, 2), (22, 1)):
        du = np.zeros_like(u)
        du[i, j] = 1e-4 * amp
        fd = (energy(u + du) - energy(u - du)) / (2 * du[i, j])
        assert f[i, j] == pytest.approx(fd, rel=1e-5, abs=1e-9 * np.abs(f).max())


def test_sri_keeps_a_mullins_memory_per_gauss_point():
    mesh = block((3, 3, 3))
    mat = OgdenRoxburgh(NeoHooke(1.0e3, 1.0e4, 1000.0), r=1.5, m=1.0)
    s = Solver(mesh, {"white_matter": mat}, dtype="float64", element="hex8-sri")
    X = mesh.nodes
    u = np.zeros_like(X)
    u[:, 0] = 0.5 * (X[:, 1] - 0.015) ** 2  # bending-like: varies within each element
    state, _ = s.advance(s.init(u0=u), 20 * s.dt)
    w_max = np.asarray(state.material[0].w_max).reshape(8, -1)  # (points, elements)
    assert w_max.shape == (8, 27)
    assert np.ptp(w_max, axis=0).max() > 0.1 * w_max.max()  # the points differ
    fields = s.cycle_fields(state)
    np.testing.assert_allclose(fields["wdev_max"], w_max.mean(axis=0), rtol=1e-12)


def test_c3d8r_reproduces_its_reference_forces_and_run():
    """The element layer kept C3D8R: forces to a few ulps, a 4 ms run to the clock's rounding.

    ``tests/data/c3d8r_reference.npz`` was written by the solver before the element
    protocol (commit b72acab): a distorted 3×3×3 block's forces and a phantom run. On
    the machine that wrote it the forces agreed bit for bit; the step is compiled with
    FMA contraction allowed, so another CPU (AMD EPYC here, 5 of 192 values) differs
    in the last bit: the check allows 8 ulps of the largest force. Both were re-written on
    2026-12-25 (session 16), when the bulk viscosity's length became each element's current
    one (``_kernel.bulk_viscous_length``): the start's half-step-back velocity already
    carries bulk viscosity, so the forces moved by 2.9e-3 of the largest, and the random
    start's u after 50 steps by 2.7e-3 of its largest value.
    """
    ref = np.load(DATA / "c3d8r_reference.npz")
    vol = np.full((3, 3, 3), REGION_ID["white_matter"], dtype=np.int32)
    m = voxels_to_mesh(vol, np.diag([0.01] * 3 + [1.0]))
    rng = np.random.default_rng(0)
    m = HexMesh(m.nodes + 0.2 * 0.01 * rng.uniform(-1, 1, m.nodes.shape), m.elements, m.region,
                m.skull_nodes)  # fmt: skip
    soft = NeoHooke(mu=1.0e3, bulk=1.0e4, density=1000.0)
    s = Solver(m, {"white_matter": soft}, dtype="float64", power_iterations=5, adaptive=False)
    u0 = 1e-3 * rng.standard_normal(m.nodes.shape)
    f_ref = ref["distorted_force"]
    np.testing.assert_allclose(s.internal_force(s.init(u0=u0)), f_ref, rtol=0,
                               atol=8 * np.finfo(np.float64).eps * np.abs(f_ref).max())  # fmt: skip
    state, _ = s.advance(s.init(u0=u0), 50 * s.dt)
    np.testing.assert_allclose(np.asarray(state.u), ref["distorted_u"], rtol=0,
                               atol=1e-12 * np.abs(ref["distorted_u"]).max())  # fmt: skip


def test_reference_geometry_of_a_voxel():
    X = (XI * 0.005)[None]
    B, V = reference_geometry(X)
    assert V[0] == pytest.approx(1e-6)
    np.testing.assert_allclose(np.abs(B[0]), 0.25 / 0.01)  # 1/(4h), h = 10 mm
    np.testing.assert_allclose(hourglass_vectors(X, B)[0], HOURGLASS_BASE)
    data = make_element("hex8-sri").prepare(Reference(B, V, X), np.ones(1), np.ones(1))
    assert data.w.sum() == pytest.approx(1e-6) and data.G.shape == (8, 8, 3)
    # the uniform gradient is the volume mean of the Gauss-point gradients
    np.testing.assert_allclose(np.einsum("q,qaj->aj", data.w, data.G) / V[0], B[0], rtol=1e-12)
