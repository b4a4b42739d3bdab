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
    r = np.asarray(k.stiffening(jnp.asarray(H), B))
    expect = np.maximum((1 / lam**2 + 2) / 3, (lam**2 + 2) / 3)
    np.testing.assert_allclose(r, expect, rtol=1e-6)
    # simple shear γ: tr C⁻¹ = tr C = 3 + γ²
    G = np.zeros((3, 3, 1))
    G[0, 1] = 0.8
    assert float(k.stiffening(jnp.asarray(G), B)[0]) == pytest.approx((3 + 0.64) / 3, rel=1e-6)


def test_compressed_block_takes_smaller_steps_and_converges_in_energy():
    """A block released from 30 % compression: the step follows the stiffening, and the energy
    error of the variable-step scheme falls at second order with the safety factor."""
    mesh = block((4, 4, 4))
    X = mesh.nodes
    u0 = np.zeros_like(X)
    u0[:, 2] = -0.3 * X[:, 2] * np.sin(np.pi * X[:, 0] / 0.04) ** 2  # up to 30 % shorter
    errors = []
    for safety in (0.8, 0.4):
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
    # at least O(dt²): halving the step divides the error by ≥ 4 (measured 0.151 → 0.016;
    # this compressible block (K/μ = 100, J down to 0.7) stiffens in its material tangent,
    # which the stiffening ratio of the step leaves out, so 0.8 is near its limit here)
    assert errors[0] < 0.2 and errors[1] < 0.25 * errors[0] and errors[1] < 0.03, errors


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
