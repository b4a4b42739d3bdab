"""Prony-series viscoelasticity against closed-form solutions (SPEC §2.3)."""

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from headimpact.errors import ParameterError
from headimpact.materials import NeoHooke, Viscoelastic, stress_path
from headimpact.precision import eps

MU = 6440.0
NEO = NeoHooke(MU, 10 * MU, 1130.0)
G, TAU = (0.6, 0.25), (1e-3, 2e-2)
VISCO = Viscoelastic(NEO, G, TAU)
N_STEPS = 41  # one compiled scan per dtype for the relaxation and ramp tests


def shear(gamma):
    F = np.broadcast_to(np.eye(3), (*np.shape(gamma), 3, 3)).copy()
    F[..., 0, 1] = gamma
    return F


def cauchy_12(P, F):
    P, F = np.asarray(P, np.float64), np.asarray(F, np.float64)
    return (P @ np.swapaxes(F, -1, -2))[..., 0, 1] / np.linalg.det(F)


def run(material, gamma, dt, dtype):
    F = jnp.asarray(shear(gamma), dtype)
    P, _, states = stress_path(material, F, jnp.asarray(dt, dtype))
    return cauchy_12(P, F), states


def closed_form_ramp(t, rate):
    """σ12 = ∫ μ(t−s) γ̇ ds for γ = rate·t (small strain)."""
    tau, g = np.asarray(TAU), np.asarray(G)
    relax = g * (t[:, None] - tau * -np.expm1(-t[:, None] / tau))
    return MU * rate * (t - relax.sum(axis=1))


def test_step_shear_relaxes_as_mu_of_t_exactly(dtype):
    # Instantaneous step (dt = 0) to γ = 0.3, then a hold with uneven steps. In simple
    # shear the scheme reproduces σ12 = μ(t) γ exactly, even at finite strain.
    gamma = np.full(N_STEPS, 0.3)
    gamma[0] = 0.0
    dt = np.concatenate([[0.0, 0.0], np.diff(np.geomspace(1e-5, 0.1, N_STEPS - 1))])
    t = np.cumsum(dt)
    s12, _ = run(VISCO, gamma, dt, dtype)
    mu_t = MU * (1 - sum(g * (1 - np.exp(-t / tau)) for g, tau in zip(G, TAU, strict=True)))
    expected = mu_t * gamma
    np.testing.assert_allclose(s12, expected, rtol=0, atol=100 * eps(dtype) * MU * 0.3)
    assert s12[-1] < 0.2 * s12[1]  # really relaxed
    assert VISCO.long_term_shear_modulus == pytest.approx(MU * 0.15)
    np.testing.assert_allclose(VISCO.relaxation_modulus(t[-1]), mu_t[-1], rtol=1e-6)


def test_constant_rate_shear_matches_closed_form_convolution(dtype):
    rate, t_end = 0.02, 0.05  # γ_max = 1e-3: small strain
    t = np.linspace(0.0, t_end, N_STEPS)
    s12, _ = run(VISCO, rate * t, np.diff(t, prepend=0.0), dtype)
    expected = closed_form_ramp(t, rate)
    # Exact for X linear in time; what remains is the O(γ²) finite-strain nonlinearity.
    tol = (1e-5 + 100 * eps(dtype)) * np.max(np.abs(expected))
    np.testing.assert_allclose(s12, expected, rtol=0, atol=tol)


def test_zero_weights_give_neo_hooke(dtype):
    rng = np.random.default_rng(5)
    F = jnp.asarray(np.eye(3) + 0.2 * rng.standard_normal((12, 3, 3)), dtype)
    P, _, states = stress_path(Viscoelastic(NEO, (0.0,), (1e-3,)), F, jnp.full(12, 1e-4, dtype))
    P_neo, _ = jax.jit(NEO.stress)(F, ())
    scale = np.max(np.abs(np.asarray(P_neo)))
    np.testing.assert_allclose(np.asarray(P), np.asarray(P_neo), atol=100 * eps(dtype) * scale)
    np.testing.assert_array_equal(np.asarray(states.dissipated), 0.0)


@cache
def sine_errors():
    """Final-time error of σ12 under γ = γ0 sin(ωt) for several step counts (float64).

    All step counts run as one batch: shorter histories are padded with dt = 0
    steps, which leave the state unchanged.
    """
    gamma0, omega, t_end = 1e-4, 2 * np.pi / 4e-3, 3e-3
    counts = np.array([8, 16, 32, 64])
    n_max = counts.max()
    dt = np.zeros((n_max, counts.size))
    gamma = np.zeros((n_max, counts.size))
    for j, n in enumerate(counts):
        t = np.linspace(0.0, t_end, n + 1)[1:]
        dt[:n, j] = t_end / n
        gamma[:, j] = gamma0 * np.sin(omega * np.concatenate([t, np.full(n_max - n, t_end)]))
    F = jnp.asarray(shear(gamma))
    P, _, _ = stress_path(VISCO, F, jnp.asarray(dt))
    s12 = cauchy_12(P[-1], F[-1])
    # σ12 = μ0 [(1 − Σg) γ(t) + Σ g_i ∫ e^{−(t−s)/τ_i} γ̇(s) ds], in closed form:
    conv = 0.0
    for g, tau in zip(G, TAU, strict=True):
        a = 1.0 / tau
        integral = (a * np.cos(omega * t_end) + omega * np.sin(omega * t_end)
                    - a * np.exp(-a * t_end)) / (a**2 + omega**2)  # fmt: skip
        conv += g * gamma0 * omega * integral
    exact = MU * ((1 - sum(G)) * gamma0 * np.sin(omega * t_end) + conv)
    return t_end / counts, np.abs(s12 - exact) / abs(exact)


def test_integration_is_second_order_in_dt():
    h, err = sine_errors()
    slope = np.polyfit(np.log(h), np.log(err), 1)[0]
    print(f"Prony time integration: errors {err}, observed order {slope:.3f}")
    assert 1.8 <= slope <= 2.2
    assert err[-1] < 1e-3


def test_energy_balance_work_equals_stored_plus_dissipated(dtype):
    # Finite-strain load–unload in simple shear over a few relaxation times.
    t = np.linspace(0.0, 0.02, 201)
    gamma = 0.4 * np.sin(np.pi * t / t[-1])
    F64 = shear(gamma)
    F = jnp.asarray(F64, dtype)
    P, _, states = stress_path(VISCO, F, jnp.asarray(np.diff(t, prepend=0.0), dtype))
    P = np.asarray(P, np.float64)
    work = np.cumsum(np.concatenate([[0.0], np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(F64, axis=0),
                                                   axis=(1, 2))]))  # fmt: skip
    stored = np.asarray(jax.jit(jax.vmap(VISCO.strain_energy))(F, states), np.float64)
    dissipated = np.asarray(states.dissipated, np.float64)
    assert dissipated[-1] > 0.3 * work.max()  # a strongly viscous cycle
    assert np.min(np.diff(dissipated)) >= -1e-3 * work.max()
    np.testing.assert_allclose(stored + dissipated, work, atol=2e-3 * work.max())


@pytest.mark.parametrize(
    ("g", "tau", "name"),
    [
        ((0.6, 0.4), (1e-3, 1e-2), "g"),
        ((0.7, 0.5), (1e-3, 1e-2), "g"),
        ((-0.1,), (1e-3,), "g[0]"),
        ((0.5,), (0.0,), "tau[0]"),
        ((0.5, 0.1), (1e-3, -1.0), "tau[1]"),
        ((0.5, 0.1), (1e-3,), "tau"),
        (("a",), (1e-3,), "g"),
    ],
)
def test_bad_prony_parameters(g, tau, name):
    with pytest.raises(ParameterError) as info:
        Viscoelastic(NEO, g, tau)
    assert info.value.name == name


def test_stress_needs_a_time_increment():
    with pytest.raises(ParameterError, match="dt"):
        VISCO.stress(jnp.eye(3), VISCO.init_state((), jnp.float64), None)


def test_the_dissipated_energy_keeps_float32_resolution_where_the_branch_energy_is_large():
    # A CSF point (the preset: μ 0.5 kPa, g 0.8, τ 1.25 ms) sheared to γ = 20 and back in
    # 16 000 steps of 0.3 µs, as a strongly sheared point of a resolved CSF layer is: its
    # branch energy w|Q|² reaches ~1e10 J/m³, and |Q_new|² − |Q_old|² written as a
    # difference of squares left the float32 running sum 4.7e-4 from float64 (3e-5 now).
    from headimpact.materials import load_library

    csf = load_library().preset("csf")
    n, dt = 16000, 3e-7

    def dissipated(dtype):
        def body(st, t):
            gam = 20.0 * jnp.sin(jnp.pi * t / (n * dt)) ** 2
            F = jnp.eye(3, dtype=dtype).at[0, 1].set(gam)
            return csf.stress(F, st, jnp.asarray(dt, dtype))[1], None

        ts = jnp.arange(1, n + 1, dtype=dtype) * dt
        st, _ = jax.jit(lambda s: jax.lax.scan(body, s, ts))(csf.init_state((), dtype))
        return float(st.dissipated)

    with jax.enable_x64(True):
        ref = dissipated(jnp.float64)
    assert abs(dissipated(jnp.float32) / ref - 1.0) < 1.5e-4
