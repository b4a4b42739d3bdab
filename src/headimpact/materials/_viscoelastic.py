"""Prony-series finite-strain viscoelasticity on the isochoric part of a base model."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import jax.numpy as jnp

from headimpact.errors import InputError, ParameterError
from headimpact.materials._base import Hyperelastic, Wrapper, check_positive, dev, kinematics

__all__ = ["Viscoelastic", "ViscoState"]

# 1 − (1 − e^{−x})/x = Σ_{k≥2} (−1)^k x^{k−1}/k!, summed where direct evaluation cancels.
_SERIES = tuple((-1.0) ** k / math.factorial(k) for k in range(2, 14))
_SERIES_BELOW = 0.5


class ViscoState(NamedTuple):
    """Internal variables of :class:`Viscoelastic` at each point (9 (n_terms + 2) + 1 numbers).

    Attributes
    ----------
    h : array (..., n_terms, 3, 3)
        Viscous stress H_i of each Prony term in the isochoric reference frame, Pa.
    x : array (..., 3, 3)
        Instantaneous isochoric stress X = J^{2/3} S_iso at the last step, Pa.
    cbar : array (..., 3, 3)
        Isochoric right Cauchy–Green tensor C̄ = J^{-2/3} C at the last step.
    dissipated : array (...)
        Viscous energy density dissipated so far, J/m³.
    """

    h: jnp.ndarray
    x: jnp.ndarray
    cbar: jnp.ndarray
    dissipated: jnp.ndarray


def _one_minus_phi1(x: jnp.ndarray) -> jnp.ndarray:
    """Return ``1 − (1 − e^{−x})/x`` without cancellation (→ x/2 as x → 0, 0 at x = 0)."""
    small = x < _SERIES_BELOW
    xs = jnp.where(small, x, 0.0)
    series = jnp.zeros_like(x)
    for c in reversed(_SERIES):
        series = series * xs + c
    series = series * xs
    xd = jnp.where(small, 1.0, x)
    return jnp.where(small, series, (xd + jnp.expm1(-xd)) / xd)


@dataclass(frozen=True)
class Viscoelastic(Wrapper):
    r"""Prony-series visco-hyperelasticity (Abaqus form), recursive integration.

    Relaxation of the isochoric response (the volumetric part is not relaxed):

    .. math::
        μ(t) = μ_0\Big[1 - \sum_i g_i \big(1 - e^{-t/τ_i}\big)\Big]

        τ_\mathrm{dev}(t) = τ_0(t) + \operatorname{dev}\!\Big[\bar F(t)
            \Big(\sum_i H_i(t)\Big) \bar F(t)^T\Big],\qquad
        H_i(t) = -\frac{g_i}{τ_i}\int_0^t e^{-(t-s)/τ_i} X(s)\, ds

    with X = F̄⁻¹ τ₀ F̄⁻ᵀ = J^{2/3} F⁻¹ P_iso the instantaneous isochoric stress pulled
    back with F̄ = J^{-1/3} F. This is SPEC §2.3's hereditary integral
    ∫ ṙ(s) F*_t⁻¹ τ₀ F*_t⁻ᵀ ds written in the reference configuration, i.e. the
    recursive one-tensor-per-term form of Simo (1987) and Holzapfel (2000, §6.10).
    P = P_iso + P_vol + dev(F̄ H F̄ᵀ) F⁻ᵀ.

    Integration scheme: over a step of length dt, X is taken linear in time and
    the convolution is integrated exactly (exponential integrator), with
    x = dt/τ_i and c₁ = 1 − (1 − e^{−x})/x:

    .. math::
        H_{i,n+1} = e^{-x} H_{i,n} - g_i\big[c_1 X_{n+1} + (1 - e^{-x} - c_1) X_n\big]

    It is exact for piecewise-linear X (any dt, including steps and holds),
    unconditionally stable, and second-order accurate in dt for smooth histories
    (it reduces to the trapezoidal rule as x → 0).

    Viscous dissipation: each term is a Maxwell branch with stress
    Q_i = g_i X + H_i and stored energy ψ_i = Q_i:Q_i/(4 μ₀ g_i) (exact in small
    strain). The branch power is Q_i : Ċ̄/2 (integrated with the trapezoidal rule)
    and the dissipation increment is power minus Δψ_i, so
    ``strain_energy + dissipated_energy`` equals the work ∫P:dF to second order
    in dt also at finite strain; pure relaxation is accounted exactly. The split
    between the two is the small-strain one: far beyond it (a CSF point sheared to
    γ ≈ 5 and back) ψ_i exceeds the work done and the dissipation turns negative,
    their sum still the work. In float32 such a point's running dissipation, of
    order ψ, then loses the work's digits: the integrator's own balance (kinetic
    energy + internal work = external work) is the check that holds there
    (``benchmarks/NOTES.md``, "The stored/dissipated split of the CSF").

    Parameters
    ----------
    base : Hyperelastic
        Decoupled base model (e.g. :class:`NeoHooke`) giving the instantaneous response.
    g : tuple of float
        Prony weights g_i ≥ 0 with Σ g_i < 1, dimensionless.
    tau : tuple of float
        Relaxation times τ_i > 0 in s, one per weight.

    Notes
    -----
    ``stress(F, state, dt)`` needs ``dt`` (s, scalar or shape ``(...)``); the
    returned state belongs to ``F``. State :class:`ViscoState`.

    References
    ----------
    Simo, J. C. (1987). On a fully three-dimensional finite-strain viscoelastic
    damage model. CMAME 60, 153–173. https://doi.org/10.1016/0045-7825(87)90107-1
    Holzapfel, G. A. (1996). On large strain viscoelasticity: continuum formulation
    and finite element applications to elastomeric structures. IJNME 39, 3903–3926.
    https://doi.org/10.1002/(SICI)1097-0207(19961130)39:22<3903::AID-NME34>3.0.CO;2-C
    """

    base: Hyperelastic
    g: tuple[float, ...]
    tau: tuple[float, ...]

    dissipation: ClassVar[str] = "viscous"
    rigid: ClassVar[bool] = False

    def __post_init__(self) -> None:
        self._check_base()
        g, tau = tuple(_floats("g", self.g)), tuple(_floats("tau", self.tau))
        if len(g) != len(tau):
            raise ParameterError("tau", tau, f"{len(g)} relaxation times, one per g")
        for i, gi in enumerate(g):
            if not (math.isfinite(gi) and gi >= 0.0):
                raise ParameterError(f"g[{i}]", gi, "g_i >= 0")
        if sum(g) >= 1.0:
            raise ParameterError("g", g, "sum(g) < 1", "the long-term modulus must stay > 0")
        for i, ti in enumerate(tau):
            check_positive(f"tau[{i}]", ti, "relaxation times are in s")
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "tau", tau)

    def abaqus_keywords(self) -> list[str]:
        """Abaqus card: the base's, instantaneous moduli, then a Prony series.

        The base's ``*HYPERELASTIC`` line gets ``MODULI=INSTANTANEOUS``; then
        ``*VISCOELASTIC, TIME=PRONY`` with one line g_i, k_i = 0, τ_i (s) per term
        (k_i = 0: the volumetric part is never relaxed, as in :meth:`stress`).
        """
        lines = self._base_abaqus_keywords()
        hyper = [i for i, line in enumerate(lines) if line.startswith("*HYPERELASTIC")]
        if len(hyper) != 1:
            raise InputError(
                f"Viscoelastic cannot write its Abaqus card: the card of its base "
                f"{type(self.base).__name__} needs exactly one *HYPERELASTIC keyword for "
                f"MODULI=INSTANTANEOUS, it has {len(hyper)}"
            )
        lines[hyper[0]] += ", MODULI=INSTANTANEOUS"
        lines.append("*VISCOELASTIC, TIME=PRONY")
        lines += [f"{g:.8g}, 0., {tau:.8g}" for g, tau in zip(self.g, self.tau, strict=True)]
        return lines

    @property
    def long_term_shear_modulus(self) -> float:
        """Fully relaxed shear modulus μ∞ = μ₀ (1 − Σ g_i) in Pa."""
        return self.shear_modulus * (1.0 - sum(self.g))

    def relaxation_modulus(self, t: Any) -> jnp.ndarray:
        """Shear relaxation modulus μ(t) in Pa at times ``t`` (s), shape of ``t``."""
        t = jnp.asarray(t)[..., None]
        g, tau = jnp.asarray(self.g), jnp.asarray(self.tau)
        return self.shear_modulus * (1.0 - jnp.sum(g * -jnp.expm1(-t / tau), axis=-1))

    def init_state(self, shape: tuple[int, ...], dtype: Any) -> ViscoState:
        """Undisturbed start: zero viscous stresses, C̄ = I, nothing dissipated."""
        n = len(self.g)
        eye = jnp.broadcast_to(jnp.eye(3, dtype=dtype), (*shape, 3, 3))
        return ViscoState(
            jnp.zeros((*shape, n, 3, 3), dtype),
            jnp.zeros((*shape, 3, 3), dtype),
            eye,
            jnp.zeros(shape, dtype),
        )

    def _branch_energy_weights(self, dtype: Any) -> jnp.ndarray:
        g = jnp.asarray(self.g, dtype)
        return jnp.where(g > 0, 1.0 / (4.0 * self.shear_modulus * jnp.where(g > 0, g, 1.0)), 0.0)

    def stress(self, F: jnp.ndarray, state: ViscoState, dt: Any) -> tuple[jnp.ndarray, ViscoState]:
        """First Piola–Kirchhoff stress in Pa at ``F`` (..., 3, 3) after a step ``dt`` (s)."""
        if dt is None:
            raise ParameterError("dt", dt, "a time increment >= 0 in s", "viscoelastic needs dt")
        J, FinvT, C = kinematics(F)
        j13 = J ** (-1.0 / 3.0)
        P_iso = self.base.isochoric_stress(F)
        X = (J ** (2.0 / 3.0))[..., None, None] * (jnp.swapaxes(FinvT, -1, -2) @ P_iso)
        X = 0.5 * (X + jnp.swapaxes(X, -1, -2))
        cbar = (j13**2)[..., None, None] * C

        g = jnp.asarray(self.g, F.dtype)[:, None, None]
        x = jnp.asarray(dt, F.dtype)[..., None] / jnp.asarray(self.tau, F.dtype)
        decay, c1 = jnp.exp(-x), _one_minus_phi1(x)
        c0 = -jnp.expm1(-x) - c1
        x_new, x_old = X[..., None, :, :], state.x[..., None, :, :]
        h = decay[..., None, None] * state.h - g * (
            c1[..., None, None] * x_new + c0[..., None, None] * x_old
        )

        # Maxwell-branch bookkeeping: power Q:dC̄/2 (trapezoidal) minus change of ψ, with
        # ψ_i = w_i |Q_i|², written as one contraction (Q_old + Q_new):(¼ ΔC̄ − w_i ΔQ_i):
        # |Q_new|² − |Q_old|² as a difference of squares lost the increment to float32
        # rounding where ψ is large (a strongly sheared CSF point), and the running sum
        # drifted (benchmarks/NOTES.md, "The stored/dissipated split of the CSF").
        q_old, q_new = g * x_old + state.h, g * x_new + h
        w = self._branch_energy_weights(F.dtype)[:, None, None]
        dcbar = 0.25 * (cbar - state.cbar)[..., None, :, :]
        increment = jnp.sum((q_old + q_new) * (dcbar - w * (q_new - q_old)), (-3, -2, -1))

        Fbar = j13[..., None, None] * F
        tau_v = dev(Fbar @ jnp.sum(h, axis=-3) @ jnp.swapaxes(Fbar, -1, -2))
        P = P_iso + self.base.volumetric_stress(F) + tau_v @ FinvT
        return P, ViscoState(h, X, cbar, state.dissipated + increment)

    def strain_energy(self, F: jnp.ndarray, state: ViscoState) -> jnp.ndarray:
        """Stored energy (1 − Σg) W_dev + Σ ψ_i + W_vol in J/m³ (state returned at F)."""
        g = jnp.asarray(self.g, F.dtype)
        q = g[:, None, None] * state.x[..., None, :, :] + state.h
        psi = jnp.sum(self._branch_energy_weights(F.dtype) * jnp.sum(q**2, (-2, -1)), -1)
        w_dev = self.base.isochoric_energy(F)
        return (1.0 - jnp.sum(g)) * w_dev + psi + self.base.volumetric_energy(F)

    def dissipated_energy(self, state: ViscoState) -> jnp.ndarray:
        """Viscous energy density dissipated so far in J/m³, shape (...)."""
        return state.dissipated

    def at_rest(self, state: ViscoState) -> ViscoState:
        """The state long after the point came to rest undeformed: every branch relaxed.

        Viscous stresses H_i decay as exp(−t/τ_i) at a fixed configuration, so a
        rest ≫ τ leaves H = 0 and, at C̄ = I, X = 0; the energy dissipated so far
        is kept (the branch energy released in that relaxation is not added).
        """
        eye = jnp.broadcast_to(jnp.eye(3, dtype=state.cbar.dtype), state.cbar.shape)
        return ViscoState(jnp.zeros_like(state.h), jnp.zeros_like(state.x), eye, state.dissipated)


def _floats(name: str, values: Any) -> list[float]:
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        raise ParameterError(name, values, "a sequence of numbers") from None
