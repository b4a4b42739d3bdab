"""The adaptive step, the two-part clock, the runaway check and the wave-speed cap in a run."""

import jax.numpy as jnp
import numpy as np
import pytest

from headimpact.errors import ParameterError
from headimpact.geometry import REGION_ID, sphere_phantom, voxels_to_mesh
from headimpact.materials import LinearElastic, NeoHooke, head_variant
from headimpact.precision import eps
from headimpact.solver import Solver
from headimpact.solver._loop import check_record

SOFT = NeoHooke(mu=1.0e3, bulk=1.0e5, density=1000.0)


def block(shape, h=0.01):
    vol = np.full(shape, REGION_ID["white_matter"], dtype=np.int32)
    return voxels_to_mesh(vol, np.diag([h, h, h, 1.0]))


def test_step_size_follows_the_stiffening():
    s = Solver(block((3, 3, 3)), {"white_matter": SOFT}, dtype="float64")
    assert s.adaptive and s.safety == pytest.approx(0.8)
    assert s.step_size(4.0) == pytest.approx(0.5 * s.dt_stable, rel=1e-15)
    assert s.step_size(0.7) == pytest.approx(s.dt_stable, rel=1e-15)  # never above the reference
    fixed = Solver(block((3, 3, 3)), {"white_matter": SOFT}, dtype="float64", adaptive=False)
    assert fixed.safety == pytest.approx(0.6) and fixed.step_size(4.0) == fixed.dt


def test_stiffening_of_a_voxel_is_the_dilatational_frequency_ratio():
    """tr(C⁻¹)/3 for a compressed cube (its bulk mode's ω² ∝ Σ|F⁻ᵀB_a|²), tr(C)/3 in tension."""
    from headimpact.solver import _kernel as k

    B = jnp.asarray(np.array([[x, y, z] for x, y, z in
                              np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T])
                    * 25.0)  # fmt: skip
    lam = np.array([0.5, 1.0, 2.0, 1.3])
    H = np.zeros((3, 3, 4))
    H[0, 0] = lam - 1.0
    inv, fwd = (1 / lam**2 + 2) / 3, (lam**2 + 2) / 3
    iso = (lam**2 + 2) / 3 / lam ** (2 / 3)  # Ī₁/3 of the stretch
    vol = np.maximum(1.0, lam**2 + 2 * lam * np.abs(lam - 1))  # J = λ: K J² and |p| = K|J − 1|
    # share 0: the volumetric bound alone; share 1: the tension bound (× Ī₁/3) where larger
    np.testing.assert_allclose(np.asarray(k.stiffening(jnp.asarray(H), B, 0.0)), inv * vol,
                               rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(np.asarray(k.stiffening(jnp.asarray(H), B, 1.0)),
                               np.maximum(inv, fwd) * iso, rtol=1e-6)  # fmt: skip
    half = np.asarray(k.stiffening(jnp.asarray(H), B, 0.5))
    np.testing.assert_allclose(half, 0.5 * inv * vol + 0.5 * np.maximum(inv, fwd) * iso, rtol=1e-6)
    # simple shear γ: tr C⁻¹ = tr C = 3 + γ² (J = 1, Ī₁ = tr C)
    G = np.zeros((3, 3, 1))
    G[0, 1] = 0.8
    assert float(k.stiffening(jnp.asarray(G), B, 0.0)[0]) == pytest.approx((3 + 0.64) / 3, rel=1e-6)


def test_a_sheared_thin_row_shortens_the_step_only_of_a_material_that_stiffens_in_tension(dtype):
    """A row 20× thinner than wide, sheared along its plane (γ = 3): its dilatational frequency
    is that of its thickness, unchanged (tr(C⁻¹M)/tr M ≈ 1), while tr(CM)/tr M ≈ 1 + γ². The
    nearly incompressible neo-Hookean (share 4μ/3 / (K + 4μ/3) ≈ 10⁻⁴) keeps its step; a
    St Venant–Kirchhoff row (share 1) stiffens by at least 1 + γ², as before."""
    import dataclasses

    from headimpact.materials import tension_share

    cubes = block((3, 3, 1))
    thin = cubes.nodes * np.array([1.0, 1.0, 0.05])  # 10 mm × 10 mm × 0.5 mm
    mesh = dataclasses.replace(cubes, nodes=thin, voxel_size=None)
    gamma = 3.0
    u0 = np.zeros_like(mesh.nodes)
    u0[:, 0] = gamma * (mesh.nodes[:, 2] - mesh.nodes[:, 2].min())  # x moves with z: in-plane shear
    nh = NeoHooke(mu=1.0e3, bulk=1.0e7, density=1000.0)  # K/μ = 10⁴, as the capped CSF's
    svk = LinearElastic(E=3.0e3, nu=0.3, density=1000.0)
    assert tension_share(nh) == pytest.approx(4e3 / 3 / (1e7 + 4e3 / 3))
    assert tension_share(svk) == 1.0
    r_nh, r_svk = (
        (s := Solver(mesh, {"white_matter": m}, dtype=dtype)).stiffening(s.init(u0=u0))
        for m in (nh, svk)
    )
    assert r_nh < 1.05  # the thin row's own frequency: unchanged but for the small share
    assert r_svk > 0.9 * (1 + gamma**2)  # tr(CM)/tr M ≈ 1 + γ² (the row's thickness term)


def test_stiffening_ahead_is_that_of_the_extrapolated_displacement(dtype):
    """``stiffening(state, ahead=τ)`` is the ratio at u + τ v: what bounds a chunk's step by
    the state it ends in, where a resolved layer stiffens fast (benchmarks/NOTES.md, "The
    resolved 3 mm sagittal divergence")."""
    mesh = block((3, 3, 3))
    X = mesh.nodes / 0.03
    s = Solver(mesh, {"white_matter": SOFT}, dtype=dtype)
    u0 = 0.002 * np.stack([X[:, 2] * X[:, 1], -(X[:, 0] ** 2), X[:, 1]], 1)
    v0 = 3.0 * np.stack([X[:, 1] ** 2, X[:, 2], -X[:, 0] * X[:, 2]], 1)
    state = s.init(u0=u0, v0=v0)
    u, v = np.asarray(state.u), np.asarray(state.v)  # the solver's (3, n) layout
    tau = 4e-3
    moved = s.stiffening(state._replace(u=jnp.asarray(u + tau * v, u.dtype)))
    ahead = s.stiffening(state, ahead=tau)
    assert ahead == pytest.approx(moved, rel=10 * eps(dtype))
    assert ahead > 1.2 * s.stiffening(state)  # the extrapolated state is the stiffer one
    assert s.stiffening(state, ahead=0.0) == s.stiffening(state)
    # one pass serves stiffening and largest_ratio of a state (the loop asks both at each
    # chunk's start), and the answer follows the state asked, not the last one
    rest = s.init()
    assert s.largest_ratio(rest) == pytest.approx(1.0, rel=1e-3)
    r_now = s.largest_ratio(state)
    assert r_now > 1.01 and s.stiffening(state) <= r_now  # 1.023 here
    assert s.largest_ratio(rest) == pytest.approx(1.0, rel=1e-3)
    assert s.largest_ratio(state) == r_now


def _tangent_frequency_ratio(solver, state, iterations=30):
    """ω²_max of M⁻¹K_t at ``state`` over that undeformed: K_t from central differences of
    the public internal force, its largest eigenvalue by Lanczos (no step-size bound used)."""
    free = np.asarray(solver.model.arrays.free, float)  # (3, n_nodes), as the state's u
    w = free / np.sqrt(np.asarray(solver.model.arrays.mass, float))[None, :]

    def largest(s0):
        u0 = np.asarray(s0.u, float)
        rest = s0._replace(v=jnp.zeros_like(s0.v))

        def A(x):
            eps = 1e-7 * (np.abs(u0).max() + 1e-3) / np.abs(x).max()
            f = [solver.internal_force(rest._replace(u=jnp.asarray(u0 + sgn * eps * w * x))).T
                 for sgn in (1.0, -1.0)]  # fmt: skip
            return w * (f[0] - f[1]) / (2 * eps)

        x = np.random.default_rng(0).standard_normal(free.shape) * free
        x, prev, beta, al, be = x / np.linalg.norm(x), np.zeros_like(x), 0.0, [], []
        for _ in range(iterations):
            y = A(x) - beta * prev
            a = float(np.sum(y * x))
            y = y - a * x
            beta = float(np.linalg.norm(y))
            prev, x = x, y / beta
            al.append(a)
            be.append(beta)
        T = np.diag(al) + np.diag(be[:-1], 1) + np.diag(be[:-1], -1)
        return np.linalg.eigvalsh(T)[-1]

    return largest(state) / largest(solver.init())


def test_the_stiffening_bound_covers_the_tangent_frequency_of_a_compressible_block():
    """Along the block's large oscillation (K/μ = 100, J from 0.78 to 1.28) the step's
    bound (Solver.stiffening) is never below the true growth of the largest eigenvalue of
    M⁻¹K_t. max(tr(C⁻¹M), tr(CM))/tr M alone (the bound before the volumetric factor and
    the share) fails here: 1.562 at t = 0.325 s where the true ratio is 1.583."""
    mesh = block((4, 4, 4))
    X = mesh.nodes
    u0 = np.zeros_like(X)
    u0[:, 2] = -0.3 * X[:, 2] * np.sin(np.pi * X[:, 0] / 0.04) ** 2
    s = Solver(mesh, {"white_matter": SOFT}, output_interval=5e-3, dtype="float64",
               bulk_viscosity=(0.0, 0.0))  # fmt: skip
    state = s.init(u0=u0)
    for t in (0.05, 0.125, 0.325):
        state, _ = s.advance(state, t)
        assert s.stiffening(state) >= _tangent_frequency_ratio(s, state), t


def _layered_block():
    """Two 10 mm brain blocks joined by a 1 mm soft row (3 × 3 columns), its own step 2× the
    brain's: the shape of a resolved CSF layer under the brain."""
    import dataclasses

    vol = np.full((3, 3, 4), REGION_ID["white_matter"], np.int32)
    vol[:, :, 1] = REGION_ID["csf"]
    mesh = voxels_to_mesh(vol, np.diag([0.01, 0.01, 0.01, 1.0]))
    z = np.array([0.0, 0.010, 0.011, 0.021, 0.031])[np.round(mesh.nodes[:, 2] / 0.01).astype(int)]
    mesh = dataclasses.replace(mesh, nodes=np.column_stack([mesh.nodes[:, :2], z]),
                               voxel_size=None)  # fmt: skip
    mats = {"white_matter": NeoHooke(mu=1.0e3, bulk=1.0e5, density=1000.0),
            "csf": NeoHooke(mu=50.0, bulk=200.0, density=1000.0)}  # fmt: skip
    return mesh, mats


def test_the_element_bound_of_one_element_is_its_frequency(dtype):
    """max_e ω_e² over the assembled ω_max² (``element_bound_ratio``): exactly 1 for a mesh of
    one element (its nodes carry its mass alone), above 1 for a mesh of many."""
    one = Solver(block((1, 1, 1)), {"white_matter": SOFT}, dtype=dtype)
    assert one.element_bound_ratio == pytest.approx(1.0, rel=100 * eps(dtype))
    many = Solver(block((3, 3, 3)), {"white_matter": SOFT}, dtype=dtype)
    assert many.element_bound_ratio > 1.5  # the assembled modes cannot breathe in every element
    assert many.info()["element_bound_ratio"] == many.element_bound_ratio


def test_a_sheared_soft_row_keeps_the_brains_step(dtype):
    """The soft row sheared by γ = 3 stiffens by r ≈ 10 (its own bound, Element.stiffening),
    but its ω_e² is a fifth of the brain's: the mesh's critical frequency barely moves
    (1.001, from the tangent). The step's growth is the element-by-element bound
    max_e r_e ω_e² / ω_max², ≈ 1.7 here, where max_e r_e alone (the rule before) gave 10.6
    and a step 2.5× shorter."""
    mesh, mats = _layered_block()
    s = Solver(mesh, mats, dtype=dtype)
    u0 = np.zeros_like(mesh.nodes)
    u0[:, 0] = 3.0 * np.clip(mesh.nodes[:, 2] - 0.010, 0.0, 0.001)  # the row sheared, γ = 3
    state = s.init(u0=u0)
    growth = s.stiffening(state)
    assert growth < 2.0  # the rule before: 10.6
    assert growth <= s.element_bound_ratio * (1 + 1e-3)  # the brain's own bound, unstiffened
    if dtype == "float64":  # central differences of the force need float64
        # (a stiffer row, K = 5 kPa, whose ω_e² is near the brain's, gives the rule before
        # and is covered too at γ = 6: 7.54 against 1.017, benchmarks/NOTES.md)
        assert growth >= _tangent_frequency_ratio(s, state)


def test_compressed_block_takes_smaller_steps_and_converges_in_energy():
    """A block released from 30 % compression: the step follows the stiffening, and the energy
    error of the variable-step scheme falls at second order with the safety factor."""
    mesh = block((4, 4, 4))
    X = mesh.nodes
    u0 = np.zeros_like(X)
    u0[:, 2] = -0.3 * X[:, 2] * np.sin(np.pi * X[:, 0] / 0.04) ** 2  # up to 30 % shorter
    errors = []
    for safety in (0.7, 0.35):
        s = Solver(mesh, {"white_matter": SOFT}, output_interval=5e-3, dtype="float64",
                   bulk_viscosity=(0.0, 0.0), safety=safety)  # fmt: skip
        state = s.init(u0=u0)
        e0 = float(state.e_start)
        state, h = s.advance(state, 0.4)
        assert s.stiffening(s.init(u0=u0)) > 1.3
        # compressed 30 %: stiffening (1/0.7² + 2)/3 = 1.35, a step 1/√1.35 = 0.86 shorter …
        assert h["dt"].min() < 0.9 * s.dt_stable
        assert h["dt"].max() > 1.1 * h["dt"].min()  # … that follows the oscillation
        total = h["kinetic"] + h["internal"] + h["hourglass"]
        assert h["kinetic"].max() > 0.2 * e0
        errors.append(np.abs(total - e0).max() / e0)
    # about O(dt²): halving the step divides the error by 3.5–4.3 (measured 0.066 → 0.0154;
    # 0.053 → 0.0153 with the bound before the share). This compressible block (K/μ = 100,
    # J 0.78–1.28) is at the edge of stability at the production safety 0.8 with either
    # bound (0.32 and 0.15 at 0.8; 0.33 and 1.0 at 0.85), although the bound covers its
    # tangent frequency (the test above): the step is re-estimated once per 5 ms interval.
    assert errors[0] < 0.1 and errors[1] < 0.3 * errors[0] and errors[1] < 0.02, errors


def test_float32_clock_lands_on_every_output_time(dtype):
    """The two-part time does not drift over thousands of steps of an awkward length."""
    mesh = block((2, 2, 2))
    s = Solver(mesh, {"white_matter": SOFT}, dtype=dtype, dt=3.3333e-6, output_interval=7.7e-4)
    state, h = s.advance(s.init(), 0.077)
    assert int(state.step) > 20000
    assert s.time(state) == pytest.approx(0.077, rel=1e-15)
    np.testing.assert_allclose(h["time"], np.arange(1, 101) * 7.7e-4, rtol=1e-15)


def test_runaway_check_uses_the_energy_supplied_not_the_net_work():
    rec = {"kinetic": 0.5, "internal": 1.0, "hourglass": 0.1, "external_work": 0.0,
           "external_work_abs": 1.0, "e_start": 0.0}  # fmt: skip
    assert check_record(rec, 0.0) is None  # frame work netting to 0: not a runaway
    assert "runaway" in check_record({**rec, "kinetic": 12.0}, 0.0)
    # a run started moving: its initial ½ m v⁻·v⁺ may be negative, the energy given is |e_start|
    moving = {**rec, "external_work_abs": 1e-9, "e_start": -6.5e-7, "kinetic": 4.7e-7,
              "internal": 0.0, "hourglass": 0.0}  # fmt: skip
    assert check_record(moving, 0.0) is None
    assert "runaway" in check_record({**moving, "kinetic": 7e-6}, 0.0)
    quiet = {**rec, "external_work_abs": 0.0, "kinetic": 1e-9, "internal": 0.0, "hourglass": 0}
    assert check_record(quiet, 0.0) is not None
    assert check_record(quiet, noise_energy=1e-8) is None  # rounding noise is not a runaway
    assert "NaN" in check_record({**rec, "internal": float("nan")}, 0.0)
    # a material's split of the work into stored and dissipated energy may be off at an
    # extreme point (a Prony branch at det F_q = 0.03): their sum is what is bounded
    split = {**rec, "internal": 12.0, "viscous_dissipated": -10.6}
    assert check_record(split, 0.0) is None
    assert "runaway" in check_record({**split, "viscous_dissipated": 0.0}, 0.0)


def test_noise_floor_scales_with_the_precision():
    mesh = sphere_phantom(0.01, 0.03)
    e32 = Solver(mesh, head_variant("he"), dtype="float32").noise_energy
    e64 = Solver(mesh, head_variant("he"), dtype="float64").noise_energy
    assert e32 / e64 == pytest.approx((eps("float32") / eps("float64")) ** 2, rel=1e-6)
    assert e32 < 1e-3  # far below the energy of an impact (≈ 0.1–1 J)


def test_wave_speed_cap_raises_the_step_and_is_reported():
    mesh = sphere_phantom(0.01, 0.03)
    plain = Solver(mesh, head_variant("he"), dtype="float64")
    capped = Solver(mesh, head_variant("he"), dtype="float64", wave_speed_cap=326.0)
    ratio = capped.dt_stable / plain.dt_stable
    # brain (1137 m/s) and CSF (1451 m/s) both capped at 326 m/s
    assert 1137.0 / 326.0 * 0.9 < ratio < 1451.0 / 326.0 * 1.05
    info = capped.info()
    assert info["wave_speed_cap"] == 326.0
    csf = info["materials"]["csf"]
    assert csf["capped"] and csf["wave_speed"] == pytest.approx(326.0)
    assert csf["bulk_modulus"] / 500.0 > 1e5 and csf["poisson_ratio"] > 0.4999
    assert not info["materials"]["falx"]["capped"]  # membranes keep their moduli
    with pytest.raises(ParameterError, match="wave_speed_cap"):
        Solver(mesh, head_variant("he"), wave_speed_cap=10.0)  # K/μ would drop below 100
    with pytest.raises(ParameterError, match="kinematics"):
        Solver(mesh, head_variant("he"), kinematics=object())


@pytest.mark.parametrize("cap", [0, 0.0, -1, -1.0, "off", False, True, "fast", float("nan"), -5.0])
def test_wave_speed_cap_is_none_auto_or_a_speed(cap):
    """The study file's sentinels (0 off, −1 auto) are the study's to translate, not ours."""
    mesh = sphere_phantom(0.01, 0.03)
    with pytest.raises(ParameterError, match="wave_speed_cap .*None.*'auto'"):
        Solver(mesh, head_variant("he"), wave_speed_cap=cap)


def test_membrane_speed_is_the_auto_cap():
    mesh = sphere_phantom(0.01, 0.03, falx=True)
    s = Solver(mesh, head_variant("he"), dtype="float32", wave_speed_cap="auto")
    membrane = LinearElastic(31.5e6, 0.45, 1130.0).wave_speed()
    assert s.wave_speed_cap == pytest.approx(membrane)
    assert jnp.isfinite(s.dt_stable)


class _MouthguardLike:
    """80 g full-sine linear acceleration (x, 0.3 y) in 8 ms with a 20 rad/s axial pulse."""

    duration = 0.02

    def angular_velocity(self, t):
        w = jnp.where(t < 0.015, 20.0 * jnp.sin(jnp.pi * t / 0.015), 0.0)
        return jnp.stack([0.0 * w, 0.0 * w, w])

    def angular_acceleration(self, t):
        a = jnp.where(t < 0.015, 20.0 * jnp.pi / 0.015 * jnp.cos(jnp.pi * t / 0.015), 0.0)
        return jnp.stack([0.0 * a, 0.0 * a, a])

    def linear_acceleration(self, t):
        a = jnp.where(t < 0.008, 80 * 9.80665 * jnp.sin(2 * jnp.pi * t / 0.008), 0.0)
        return jnp.stack([a, 0.3 * a, 0.0 * a])


def test_linear_acceleration_on_the_10mm_head_is_not_a_runaway():
    """The review's false alarm: measured impacts with linear acceleration on the 10 mm head
    "diverged" at 1 ms. The frame force's work nets out as the acceleration reverses, so the
    check bounds the stored energy by Σ|dW|; here the run completes, the stored energy
    follows the net work (ratio 0.81–1.01 measured) and the balance closes (5.5e-4)."""
    from headimpact.geometry import build_head
    from headimpact.materials import region_densities

    mats = head_variant("mullins")
    mesh = build_head(resolution_mm=10, densities=region_densities(mats)).mesh
    s = Solver(mesh, mats, _MouthguardLike(), dtype="float32", output_interval=5e-4)
    _, h = s.advance(s.init(), 0.012)  # raises on a runaway
    stored = h["kinetic"] + h["internal"] + h["hourglass"]
    spent = h["bulk_viscous"] + h["damage_dissipated"] + h["viscous_dissipated"]
    assert np.all(stored <= 1.05 * np.abs(h["external_work"]))
    assert stored.max() > 1e-4  # the brain really is loaded
    W = np.abs(h["external_work"]).max()
    assert np.abs(stored + spent - h["external_work"]).max() < 2e-3 * W


def _brick(sides):
    """One free hexahedron of white matter with sides (a, b, t) in m."""
    import dataclasses

    mesh = block((1, 1, 1), h=1.0)
    nodes = mesh.nodes * np.asarray(sides)
    return dataclasses.replace(mesh, nodes=nodes, voxel_size=None)


def _bulk_viscous_damping_ratio(sides, b1, dtype):
    """ξ of one free element's dilatational mode (corners along B_a), from its energy:
    the bulk-viscous dissipation over ∫ 2ω E dt across three periods."""
    mesh = _brick(sides)
    c = mesh.nodes.mean(axis=0)
    u0 = 1e-4 * (mesh.nodes - c) * (min(sides) / np.asarray(sides)) ** 2  # ∝ B_a, H_tt = 1e-4
    probe = Solver(mesh, {"white_matter": NeoHooke(mu=10.0, bulk=1.0e5, density=1000.0)},
                   dtype=dtype, bulk_viscosity=(b1, 0.0))  # fmt: skip
    omega = probe.omega_max
    period = 2 * np.pi / omega
    s = Solver(mesh, {"white_matter": NeoHooke(mu=10.0, bulk=1.0e5, density=1000.0)},
               dtype=dtype, bulk_viscosity=(b1, 0.0), output_interval=period / 64)  # fmt: skip
    state, h = s.advance(s.init(u0=u0), 3 * period)
    energy = h["kinetic"] + h["internal"] + h["hourglass"]
    spent = h["bulk_viscous"][-1] - h["bulk_viscous"][0]
    return spent / (2 * omega * np.trapezoid(energy, h["time"]))


def test_bulk_viscosity_damps_a_thin_element_like_a_cube(dtype):
    """The linear bulk viscosity's damping ratio in an element's dilatational mode is √3 b₁
    for a cube and for a plate 5× thinner than wide alike (its length is the element's current
    characteristic length, √(3/2)/|F⁻ᵀB|). With V^{1/3} as the length, the plate's was
    1.75× the cube's, the plate diverged at the solver's own step, and a thin, compressed CSF
    row of the faired head reached ξ ≈ 2–7, which halved its damped stability limit below the
    step (benchmarks/NOTES.md)."""
    b1 = 0.06
    cube = _bulk_viscous_damping_ratio((0.01, 0.01, 0.01), b1, dtype)
    plate = _bulk_viscous_damping_ratio((0.01, 0.01, 0.002), b1, dtype)
    assert cube == pytest.approx(np.sqrt(3) * b1, rel=0.05)
    assert plate == pytest.approx(cube, rel=0.05)
