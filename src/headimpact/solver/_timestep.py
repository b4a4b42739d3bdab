"""Stable time step: Lanczos on the assembled M⁻¹K, scaled by the current deformation."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from headimpact.solver import _kernel as k

__all__ = ["DEFAULT_SAFETY", "FIXED_STEP_SAFETY", "element_eigenvalues", "max_eigenvalue",
           "stable_step"]  # fmt: skip

#: Default safety factor on the critical step of the current state (adaptive step:
#: the reference estimate divided by √(the growth bound of ``Solver.stiffening``: the
#: largest element stiffening ratio, or each element's own frequency² times its ratio
#: where that is smaller), re-evaluated
#: every output interval, and where the ratio is ≥ 10 also at the displacement
#: extrapolated to the chunk's end; :func:`headimpact.solver._kernel.stiffening`,
#: ``_loop._bounded_end``). It covers the Lanczos estimate's approach from below and
#: the deformation within one chunk that the extrapolation does not bound.
DEFAULT_SAFETY = 0.8
#: Safety factor of a fixed step (``adaptive=False``): the step is set once from the
#: undeformed mesh, and an element compressed to a stretch λ_min has a critical
#: step shorter by ≈ λ_min: 0.6 = 0.9 × 0.67 covers principal log strains down to
#: ≈ −0.4 (the 5–6 mm phantom diverged at 0.9 and ran at 0.6; 30 % uniaxial
#: compression needed 0.5).
FIXED_STEP_SAFETY = 0.6


def max_eigenvalue(element, arr, iterations: int = 100, seed: int = 0) -> float:
    r"""Largest eigenvalue :math:`\omega_{max}^2` of :math:`M^{-1}K` at the reference state.

    ``K`` is the stiffness of the assembled mesh linearised at u = 0: for every
    material here (neo-Hooke, Mullins, Prony, St Venant–Kirchhoff) the tangent at
    F = I is isotropic elasticity with the material's bulk and (instantaneous)
    shear moduli, :math:`\sigma = \lambda\,\mathrm{tr}\,\varepsilon I + 2\mu\varepsilon`,
    plus the hourglass stiffness. It is applied matrix-free to the symmetric
    form M^{-1/2} K M^{-1/2} on the free dofs, and the largest Ritz value of
    ``iterations`` Lanczos steps (no reorthogonalisation: the extreme Ritz value
    still converges, much faster than power iteration on a large voxel mesh
    whose spectrum is dense near the top) is returned. It approaches λ_max from
    below; the safety factor covers the remainder and nonlinear stiffening.
    The stiffness is the element formulation's own (:meth:`Element.stiffness`,
    stabilisation included).
    """
    lame = arr.lame

    def Kx(x):
        cu = k.corners(x, arr.conn)
        fc = element.stiffness(arr.element, arr.B, arr.volume, cu, lame[0], lame[1])
        return k.assemble(fc, arr.incidence)

    sqrt_minv = arr.free / jnp.sqrt(arr.mass)[None, :]

    def A(x):  # the symmetric form M^{-1/2} K M^{-1/2} on the free dofs
        return sqrt_minv * Kx(sqrt_minv * x)

    @jax.jit
    def lanczos(x):
        def body(i, c):
            v_prev, v, beta, al, be = c
            w = A(v) - beta * v_prev
            a = jnp.sum(w * v)
            w = w - a * v
            b = jnp.sqrt(jnp.sum(w * w))
            v_new = w / jnp.where(b > 0, b, 1.0)
            return v, v_new, b, al.at[i].set(a), be.at[i].set(b)

        x = x / jnp.sqrt(jnp.sum(x * x))
        zeros = jnp.zeros(iterations, x.dtype)
        c = (jnp.zeros_like(x), x, jnp.zeros((), x.dtype), zeros, zeros)
        return jax.lax.fori_loop(0, iterations, body, c)[3:]

    rng = np.random.default_rng(seed)
    x0 = jnp.asarray(rng.standard_normal(arr.X.shape), arr.X.dtype) * arr.free
    al, be = (np.asarray(a, float) for a in lanczos(x0))
    n = iterations
    if np.any(be[:-1] <= 0):  # invariant subspace found: T is complete before n
        n = int(np.argmax(be[:-1] <= 0)) + 1
    T = np.diag(al[:n]) + np.diag(be[: n - 1], 1) + np.diag(be[: n - 1], -1)
    return float(np.linalg.eigvalsh(T)[-1])


def element_eigenvalues(element, arr, element_mass, iterations: int = 64, seed: int = 1):
    r"""Each element's own largest eigenvalue :math:`\omega_e^2` of :math:`M_e^{-1}K_e`, (n_el,).

    :math:`K_e` is the element's stiffness at u = 0 (:meth:`Element.stiffness`, its
    stabilisation included, as :func:`max_eigenvalue` assembles it) and :math:`M_e` its own
    lumped mass, ``element_mass``/8 (kg) at each corner: the part of the nodal masses it
    contributes. By the element eigenvalue inequality (Irons & Treharne 1971; Hughes,
    *The Finite Element Method*, 2000, §9.3) the assembled :math:`\omega_{max}^2` is at
    most :math:`\max_e \omega_e^2`, in the undeformed mesh and, with each element's
    stiffening ratio applied to its own :math:`\omega_e^2`, in a deformed one.

    Power iteration on all elements at once (``iterations`` products), then the Rayleigh
    quotient. It approaches each :math:`\omega_e^2` from below; a one-point element's
    highest (dilatational) mode is well separated from the next (∝ K against ∝ μ), and the
    tests compare the result with a dense eigensolver.
    """
    lame = arr.lame
    m = jnp.asarray(np.asarray(element_mass) / 8.0, arr.volume.dtype)

    def K(x):
        return element.stiffness(arr.element, arr.B, arr.volume, x, lame[0], lame[1])

    def normalised(x):
        return x / jnp.sqrt(jnp.sum(x * x, axis=(0, 1)))

    @jax.jit
    def run(x):
        x = jax.lax.fori_loop(0, iterations, lambda i, x: normalised(K(x)), normalised(x))
        return jnp.sum(x * K(x), axis=(0, 1)) / m

    rng = np.random.default_rng(seed)
    n = arr.volume.shape[0]
    x0 = jnp.asarray(rng.standard_normal((8, 3, n)), arr.volume.dtype)
    return np.asarray(run(x0), float)


def stable_step(lam_max: float, safety: float, b1: float) -> float:
    r"""Critical step with bulk-viscous damping times a safety factor.

    .. math::
        \Delta t = s\,\frac{2}{\omega_{max}}\left(\sqrt{1+\xi^2}-\xi\right),\quad \xi = b_1

    (Abaqus Analysis User's Guide, "Explicit dynamic analysis": stability limit
    with the linear bulk-viscosity damping ratio ξ in the highest mode).
    """
    omega = math.sqrt(max(lam_max, 1e-300))
    return safety * 2.0 / omega * (math.sqrt(1.0 + b1 * b1) - b1)
