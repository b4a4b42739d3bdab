"""Verification of the explicit solver on small meshes (patch, waves, energy, frames)."""

import jax.numpy as jnp
import numpy as np
import pytest

from headimpact.errors import CheckpointError, InstabilityError, ParameterError
from headimpact.geometry import REGION_ID, HexMesh, sphere_phantom, voxels_to_mesh
from headimpact.materials import NeoHooke, OgdenRoxburgh, head_variant
from headimpact.precision import eps
from headimpact.solver import ELEMENTS, Solver

SOFT = NeoHooke(mu=1.0e3, bulk=1.0e4, density=1000.0)

#: every element formulation passes the verification tests below
each_element = pytest.mark.parametrize("element", sorted(ELEMENTS))


def block(shape, h=0.01, region="white_matter", skull_layer=False):
    """Voxel block with one corner at the origin; optional one-voxel skull container."""
    vol = np.full(shape, REGION_ID[region], dtype=np.int32)
    if skull_layer:
        vol[[0, -1], :, :] = vol[:, [0, -1], :] = vol[:, :, [0, -1]] = REGION_ID["skull"]
    return voxels_to_mesh(vol, np.diag([h, h, h, 1.0]))


def distorted(mesh, amount, seed=0):
    rng = np.random.default_rng(seed)
    nodes = mesh.nodes + amount * mesh.voxel_size * rng.uniform(-1, 1, mesh.nodes.shape)
    return HexMesh(nodes, mesh.elements, mesh.region, mesh.skull_nodes)


def interior_nodes(mesh):
    lo, hi = mesh.nodes.min(0), mesh.nodes.max(0)
    X = mesh.nodes
    return np.flatnonzero(np.all((X > lo + 1e-9) & (X < hi - 1e-9), axis=1))


def at_rest(state):
    """Zero the half-step velocity (init starts it at -dt/2 a(u0))."""
    return state._replace(v=jnp.zeros_like(state.v))


class Spin:
    """ω(t) = ω0 sin²(πt/T) about a fixed axis for t < T, then constant (head frame)."""

    def __init__(self, w0, T, axis):
        self.w0, self.T = w0, T
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.duration = 2 * T

    def angular_velocity(self, t):
        s = jnp.where(t < self.T, jnp.sin(jnp.pi * t / self.T) ** 2, 1.0)
        return self.w0 * s * self.axis

    def angular_acceleration(self, t):
        ds = jnp.where(t < self.T, jnp.pi / self.T * jnp.sin(2 * jnp.pi * t / self.T), 0.0)
        return self.w0 * ds * self.axis


# -- patch test and objectivity ----------------------------------------------------------
@each_element
def test_patch_homogeneous_deformation_gives_zero_interior_force(dtype, element):
    base = block((3, 3, 3))
    inner = interior_nodes(base)
    mesh = distorted(base, 0.2)
    A = np.array([[0.05, 0.02, -0.01], [0.01, -0.03, 0.02], [0.0, 0.04, 0.02]])
    solver = Solver(mesh, {"white_matter": SOFT}, dtype=dtype, power_iterations=5,
                    element=element)  # fmt: skip
    assert not solver.model.uniform  # general-hexahedron path
    state = at_rest(solver.init(u0=mesh.nodes @ A.T))
    f = solver.internal_force(state)
    assert len(inner) == 8
    scale = np.abs(f).max()  # boundary nodes carry the traction
    assert scale > 0
    assert np.abs(f[inner]).max() < 50 * eps(dtype) * scale
    # the strain is the same homogeneous value everywhere
    mps = solver.cycle_fields(state)["mps"]
    assert np.ptp(mps) < 50 * eps(dtype) * np.abs(mps).max()
    # ... and the public deformation gradient is exactly I + A in every element
    F = solver.deformation_gradient(state)
    assert F.shape == (mesh.n_elements, 3, 3)
    assert np.abs(F - (np.eye(3) + A)).max() < 50 * eps(dtype)


@each_element
def test_rigid_rotation_gives_zero_strain_and_force(dtype, element):
    mesh = distorted(block((3, 3, 3)), 0.2, seed=1)
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    th = 0.3
    R = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
    solver = Solver(mesh, {"white_matter": SOFT}, dtype=dtype, power_iterations=5,
                    element=element)  # fmt: skip
    state = at_rest(solver.init(u0=mesh.nodes @ (R - np.eye(3)).T))
    fields = solver.cycle_fields(state)
    assert np.abs(fields["mps"]).max() < 20 * eps(dtype)
    # force scale: 1 % volumetric strain of one element
    ref = SOFT.bulk * 0.01 * 0.01**2
    assert np.abs(solver.internal_force(state)).max() < 20 * eps(dtype) * ref / 0.01


class Steady:
    """ω(t) = ω0 about a fixed axis for all t ≥ 0 (head frame): no angular acceleration."""

    def __init__(self, w0, axis, duration=1.0):
        self.w = w0 * np.asarray(axis, float) / np.linalg.norm(axis)
        self.duration = duration

    def angular_velocity(self, t):
        return jnp.asarray(self.w) * jnp.ones_like(t)

    def angular_acceleration(self, t):
        return jnp.zeros(3) * t


def test_rigid_skull_rotation_leaves_brain_unstrained_in_skull_frame(dtype):
    r"""A brain co-rotating with its skull stays unstrained; spun up from rest, it strains.

    The brain starts at rest in the skull frame, i.e. with the skull's velocity
    ω × r (a rigid rotation of the whole head), and ω is constant. Its only load
    is then the centrifugal body force ρ ω × (ω × r), the gradient of
    ½ ρ |ω × r|², which a pressure p ≤ ½ ρ ω² R² balances: the strain is the
    compression p / K and the deviatoric strain that compressibility allows, of
    the same order, times ≤ 2 for the load applied at t = 0. So

    .. math:: \mathrm{MPS} \le \rho\,\omega^2 R^2 / K + 50\,\varepsilon

    with R the largest distance of a brain node from the centre and 50 ε the
    rounding of u (the measured MPS is 0.2 ρω²R²/K in float64, ≈ 5 ε in
    float32). Reaching the same ω from rest within 5 ms adds the Euler force
    ρ α × r, which is no gradient (it shears): its MPS is > 10³ times the bound,
    so the bound tells an unstrained brain from a strained one.
    """
    mesh = block((6, 6, 6), skull_layer=True)
    brain_he = head_variant("he")["white_matter"]  # K / μ = 2.3e5, as brain tissue
    centre = mesh.nodes.mean(axis=0)
    brain_nodes = mesh.elements[mesh.region == REGION_ID["white_matter"]].ravel()
    R = np.linalg.norm(mesh.nodes[brain_nodes] - centre, axis=1).max()
    w0, T = 30.0, 0.005
    bound = brain_he.density * w0**2 * R**2 / brain_he.bulk + 50 * eps(dtype)
    mps = {}
    for case, kin in (("co-rotating", Steady(w0, (0, 1, 0))), ("spun up", Spin(w0, T, (0, 1, 0)))):
        solver = Solver(mesh, {"white_matter": brain_he}, kin, dtype=dtype, center=centre)
        state, hist = solver.advance(solver.init(), T)
        assert hist["time"][-1] == pytest.approx(T)
        cmps = solver.cycle_fields(state)["cmps"]  # running maximum over the run
        mps[case] = np.nanmax(cmps)
    assert mps["co-rotating"] < bound
    assert mps["spun up"] > 1e3 * bound


# -- wave speeds ---------------------------------------------------------------------------
def _standing_wave_speed(component, element):
    """Quarter-period of a standing wave u_c = A sin(πx/L) in a bar: c = L / (2 t0)."""
    n, h = 40, 0.005
    mesh = block((n, 1, 1), h=h)
    X = mesh.nodes
    L = n * h
    fixed = np.ones((mesh.n_nodes, 3), bool)
    fixed[:, component] = False
    ends = (X[:, 0] < 1e-9) | (X[:, 0] > L - 1e-9)
    fixed[ends] = True
    mat = NeoHooke(mu=1.0e4, bulk=5.0e4, density=1000.0)
    solver = Solver(mesh, {"white_matter": mat}, dtype="float64", fixed_dofs=fixed,
                    element=element)  # fmt: skip
    u0 = np.zeros_like(X)
    u0[:, component] = 1e-5 * L * np.sin(np.pi * X[:, 0] / L)
    state = solver.init(u0=u0)
    mid = int(np.argmin(np.abs(X[:, 0] - L / 2) + X[:, 1] + X[:, 2]))
    prev = float(state.u[component, mid])
    for i in range(100000):
        state = solver.step(state)
        cur = float(state.u[component, mid])
        if cur <= 0:
            t0 = (i + prev / (prev - cur)) * solver.dt
            return L / (2 * t0), mat
        prev = cur
    raise AssertionError("no zero crossing")


@each_element
def test_shear_wave_speed(element):
    c, mat = _standing_wave_speed(1, element)
    assert c == pytest.approx(np.sqrt(mat.mu / mat.density), rel=0.02)


@each_element
def test_dilatational_wave_speed(element):
    c, mat = _standing_wave_speed(0, element)
    assert c == pytest.approx(mat.wave_speed(), rel=0.02)


# -- energy ----------------------------------------------------------------------------------
def _released_block(material, steps=10_000, safety=0.9, element="c3d8r"):
    mesh = block((3, 3, 3))
    X = mesh.nodes / 0.03
    u0 = 0.0005 * np.stack([np.sin(np.pi * X[:, 1]), X[:, 2] * X[:, 0], np.cos(X[:, 0])], 1)
    kw = {"dtype": "float64", "bulk_viscosity": (0, 0), "safety": safety, "element": element}
    probe = Solver(mesh, {"white_matter": material}, **kw)
    n_out = 100
    solver = Solver(mesh, {"white_matter": material}, output_interval=n_out * probe.dt_stable, **kw)
    state = solver.init(u0=u0)
    e0 = solver.run_chunk(state, 0, solver.dt)[1]
    _, hist = solver.advance(state, steps * solver.dt)
    assert len(hist["time"]) == steps // n_out
    # the leapfrog-conserved total: kinetic ½ m v⁻·v⁺ is slightly negative at rest
    return float(e0["kinetic"] + e0["internal"] + e0["hourglass"]), hist


@each_element
def test_undamped_block_conserves_energy(element):
    e0, h = _released_block(SOFT, element=element)
    total = h["kinetic"] + h["internal"] + h["hourglass"]
    assert h["kinetic"].max() > 0.3 * e0  # it really oscillates
    assert np.abs(total - e0).max() < 0.01 * e0


@each_element
def test_mullins_dissipation_accounts_for_the_energy_loss(element):
    # η(W) is a sharp nonlinearity: a smaller step keeps the O(Δt²) energy error small
    e0, h = _released_block(OgdenRoxburgh(SOFT, r=1.5, m=10.0), safety=0.6, element=element)
    stored = h["kinetic"] + h["internal"] + h["hourglass"]
    assert (e0 - stored).max() > 0.05 * e0  # damage takes energy out of the motion
    total = stored + h["damage_dissipated"]
    assert np.abs(total - e0).max() < 0.01 * e0
    assert h["eta_min"].min() < 0.99


# -- frames ------------------------------------------------------------------------------------
@each_element
def test_skull_frame_matches_inertial_frame(element):
    mesh = block((6, 6, 6), skull_layer=True)
    mat = NeoHooke(mu=2.0e3, bulk=4.0e4, density=1000.0)
    kin = Spin(20.0, 0.02, (1.0, 2.0, 3.0))
    center = np.array([0.05, -0.02, 0.07])  # off-centre rotation axis
    out = {}
    for frame in ("skull", "inertial"):
        s = Solver(mesh, {"white_matter": mat}, kin, dtype="float64", frame=frame,
                   center=center, dt=5e-6, element=element)  # fmt: skip
        state, _ = s.advance(s.init(), 0.02)
        out[frame] = s.cycle_fields(state)
    for key in ("cmps", "mps"):
        a, b = out["skull"][key], out["inertial"][key]
        ok = np.isfinite(a)
        assert np.abs(a[ok]).max() > 1e-3
        assert np.abs(a[ok] - b[ok]).max() < 1e-6 * np.abs(a[ok]).max()


# -- state, checkpoints, errors ----------------------------------------------------------------
def test_checkpoint_resume_is_bit_for_bit():
    mesh = sphere_phantom(0.01, 0.03)
    solver = Solver(mesh, head_variant("mullins"), Spin(20.0, 0.004, (0, 1, 0)), dtype="float32")
    s1, _ = solver.advance(solver.init(), 0.002)
    s2 = solver.state_from_dict(solver.state_to_dict(s1))
    a, ha = solver.advance(s1, 0.004)
    b, hb = solver.advance(s2, 0.004)
    da, db = solver.state_to_dict(a), solver.state_to_dict(b)
    assert da.keys() == db.keys()
    for key in da:
        np.testing.assert_array_equal(da[key], db[key])
    np.testing.assert_array_equal(ha["mps95"], hb["mps95"])
    with pytest.raises(CheckpointError):
        solver.state_from_dict({})


def test_cycle_fields_in_original_order_and_reset():
    mesh = sphere_phantom(0.01, 0.03)
    solver = Solver(mesh, head_variant("mullins"), Spin(30.0, 0.004, (0, 0, 1)), dtype="float32")
    state, hist = solver.advance(solver.init(), 0.003)
    f = solver.cycle_fields(state)
    skull = mesh.region == REGION_ID["skull"]
    assert f["cmps"].shape == (mesh.n_elements,)
    assert np.all(np.isnan(f["cmps"][skull])) and np.all(np.isfinite(f["cmps"][~skull]))
    assert np.all(f["cmps"][~skull] >= f["mps"][~skull] - 1e-7)
    brain = mesh.brain_mask()
    assert np.all(f["wdev_max"][brain] >= 0) and f["wdev_max"][brain].max() > 0
    assert np.all(f["eta"][brain] <= 1.0)
    r = solver.cycle_fields(solver.reset_cycle(state))
    np.testing.assert_allclose(r["cmps"][~skull], f["mps"][~skull])
    assert set(hist) >= {"time", "mps95", "mpsr95", "kinetic", "internal", "hourglass"}
    assert hist["external_work"][-1] != 0


def test_too_large_step_raises_instability_with_context():
    mesh = block((3, 3, 3))
    probe = Solver(mesh, {"white_matter": SOFT}, dtype="float64")
    dt = 3 * probe.dt_stable
    solver = Solver(mesh, {"white_matter": SOFT}, dtype="float64", dt=dt, output_interval=10 * dt)
    state = solver.init(u0=1e-4 * np.random.default_rng(0).standard_normal(mesh.nodes.shape))
    with pytest.raises(InstabilityError) as info:
        solver.advance(state, 2000 * solver.dt)
    err = info.value
    assert err.region == "white_matter" and 0 <= err.element < mesh.n_elements
    assert "smaller" in str(err) and err.time > 0
    # the message also names the element that set the step at the last good output
    stiff, region = solver.stiffest_element(err.state)
    assert 0 <= stiff < mesh.n_elements and region == "white_matter"
    assert f"element {stiff} (region white_matter) was the stiffest" in str(err)
    assert err.stiffest == (stiff, region)
    assert isinstance(err.history["time"], np.ndarray)
    assert np.all(np.isfinite(np.asarray(err.state.u)))


@each_element
def test_stable_step_of_a_uniform_voxel_mesh_is_the_lattice_bound(dtype, element):
    r"""The critical step of a uniform voxel block in a fixed skull is h / c, within 4 %.

    One-point (uniform-gradient) hexahedra of size h with lumped nodal mass ρh³
    on an infinite lattice: a plane wave u = U e^{ik·x} has
    ω² = (λ + 2μ)|g|²/ρ (longitudinal), |g|² = (4/h²) Σ_I sin²θ_I Π_{J≠I} cos²θ_J,
    θ = kh/2, largest (= 4/h²) for kh = (π, 0, 0): ω_max = 2c/h, Δt_crit = h/c,
    c = √((K + 4μ/3)/ρ). (The single-element bound 2√3 c/h, Δt = h/(c√3), is
    reached only by the lighter nodes of a free boundary.) With the skull nodes
    fixed, every free node has its full mass and the free problem is the lattice's
    restricted to them, so ω_max ≤ 2c/h; the mode x-alternating in one direction
    and smooth in the others, over m free nodes per direction, gives
    ω_max ≥ (2c/h) cos³(π/(2(m + 1))) (the λ part alone). Lanczos approaches
    ω_max from below. The brain (K/μ = 2.3e5) makes the shear and hourglass
    terms negligible, and F-bar (hex8-sri) shares the one-point volumetric part.
    The solver's step is Δt_crit (√(1 + b₁²) − b₁) (bulk viscosity b₁ = 0.06)
    times the safety factor, shortened to fill each output interval.
    """
    n, h = 12, 0.01
    mesh = block((n, n, n), h=h, skull_layer=True)
    brain_he = head_variant("he")["white_matter"]
    solver = Solver(mesh, {"white_matter": brain_he}, dtype=dtype, element=element)
    info = solver.info()
    c, b1 = brain_he.wave_speed(), 0.06
    damping = np.sqrt(1 + b1**2) - b1
    ratio = info["dt_critical"] / damping / (h / c)  # Δt_crit / (h/c)
    m = n - 3  # free nodes per direction: the skull layer and the brain's outer nodes are fixed
    upper = 1 / np.cos(np.pi / (2 * (m + 1))) ** 3  # 1.038
    assert 1 - 10 * eps(dtype) <= ratio <= upper * (1 + 1e-3)
    # the reported step: safety × the critical step, shortened to fill the output interval
    reported = info["dt_over_h_c_min"]
    full = info["safety"] * damping * ratio
    assert full * (1 - 1 / info["steps_per_output"]) <= reported <= full * (1 + 1e-9)


def test_stable_step_keeps_a_head_like_phantom_stable():
    mesh = sphere_phantom(0.01, 0.03)
    solver = Solver(mesh, head_variant("he"), Spin(30.0, 0.004, (1, 0, 0)), dtype="float32")
    info = solver.info()
    assert info["dt"] <= info["dt_stable"] == pytest.approx(info["safety"] * info["dt_critical"])
    _, hist = solver.advance(solver.init(), 0.004)
    assert np.all(np.isfinite(hist["kinetic"]))


def test_settle_brings_the_brain_to_rest_and_keeps_the_material_memory():
    from math import erf

    from headimpact.materials import Viscoelastic

    mesh = sphere_phantom(0.006, 0.03)
    variant = head_variant("lvhe")
    variant["white_matter"] = OgdenRoxburgh(NeoHooke(6440.0, 1.46e9, 1130.0), 1.2, 50.0, 0.0)
    rng = np.random.default_rng(0)
    solver = Solver(mesh, variant, None, dtype="float64")
    state = solver.init(u0=2e-4 * rng.normal(size=(mesh.n_nodes, 3)))
    state, _ = solver.advance(state, 200 * solver.dt, progress=False)
    settled = solver.settle(state)
    assert float(jnp.abs(settled.u).max()) == 0.0 and float(jnp.abs(settled.v).max()) == 0.0
    assert int(settled.step) == int(state.step)
    for g, before, after in zip(solver.model.groups, state.material, settled.material, strict=True):
        if isinstance(g.material, OgdenRoxburgh):
            w_max = np.asarray(before.w_max)
            assert w_max.max() > 0
            np.testing.assert_array_equal(np.asarray(after.w_max), w_max)
            expect = 1.0 - np.array([erf(w / 50.0) for w in w_max]) / 1.2
            np.testing.assert_allclose(np.asarray(after.eta), expect, rtol=1e-12)
        if isinstance(g.material, Viscoelastic):
            assert float(jnp.abs(before.h).max()) > 0
            assert float(jnp.abs(after.h).max()) == 0.0
            np.testing.assert_array_equal(after.dissipated, before.dissipated)
    # at rest and undeformed: no internal force, no strain
    assert float(jnp.abs(solver.internal_force(settled)).max()) == 0.0
    with pytest.raises(ParameterError, match="frame"):
        Solver(mesh, variant, None, dtype="float64", frame="inertial").settle(settled)


def test_a_run_may_change_its_step_at_any_time():
    """Variable-step central differences: halving dt mid-run costs less than the coarse error."""
    mesh = block((3, 3, 3))
    X = mesh.nodes / 0.03
    u0 = 0.0005 * np.stack([np.sin(np.pi * X[:, 1]), X[:, 2] * X[:, 0], np.cos(X[:, 0])], 1)
    kw = {"dtype": "float64", "bulk_viscosity": (0, 0), "safety": 0.5}
    coarse = Solver(mesh, {"white_matter": SOFT}, adaptive=False, **kw)
    fine = Solver(mesh, {"white_matter": SOFT}, dt=coarse.dt / 2, **kw)
    assert fine.steps_per_output == 2 * coarse.steps_per_output
    t_switch, t_end = 300 * coarse.dt, 900 * coarse.dt
    s, _ = coarse.advance(coarse.init(u0=u0), t_switch)
    s = fine.adopt(s)
    assert int(s.step) == 300 and abs(fine.time(s) - t_switch) < 1e-15
    s, _ = fine.advance(s, t_end)
    assert int(s.step) == 300 + 1200 and abs(fine.time(s) - t_end) < 1e-15
    ref, _ = fine.advance(fine.init(u0=u0), t_end)
    # the switch costs no more than running coarse throughout (an O(dt²) scheme)
    ref_coarse, _ = coarse.advance(coarse.init(u0=u0), t_end)
    err = float(jnp.abs(s.u - ref.u).max())
    assert err < float(jnp.abs(ref_coarse.u - ref.u).max())
    with pytest.raises(CheckpointError):
        fine.adopt(Solver(block((2, 3, 3)), {"white_matter": SOFT}, **kw).init())


def test_recover_fades_the_mullins_memory_and_complete_gives_the_intact_brain():
    mesh = sphere_phantom(0.006, 0.024)
    variant = head_variant("he")
    variant["white_matter"] = OgdenRoxburgh(
        NeoHooke(6440.0, 1.46e9, 1130.0), 1.2, 50.0, 0.0, "exponential", 100.0
    )
    rng = np.random.default_rng(1)
    solver = Solver(mesh, variant, None, dtype="float64")
    state = solver.init(u0=2e-4 * rng.normal(size=(mesh.n_nodes, 3)))
    state, _ = solver.advance(state, 100 * solver.dt, progress=False)
    settled = solver.settle(state)
    w0 = np.nan_to_num(solver.cycle_fields(settled)["wdev_max"])
    assert w0.max() > 0
    healed = solver.recover(settled, 100.0)
    np.testing.assert_allclose(
        np.nan_to_num(solver.cycle_fields(healed)["wdev_max"]), w0 / np.e, rtol=1e-12
    )
    assert int(healed.step) == int(settled.step)
    np.testing.assert_array_equal(np.asarray(healed.u), np.asarray(settled.u))
    intact = solver.recover(settled, 5.0, complete=True)
    fresh = solver.cycle_fields(solver.init())
    for key in ("eta", "wdev_max"):
        np.testing.assert_array_equal(solver.cycle_fields(intact)[key], fresh[key])
