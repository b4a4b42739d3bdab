"""The material scalariser against jax.vmap for every built-in material, and its fallback."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from headimpact.materials import head_variant
from headimpact.materials._capping import cap_wave_speed
from headimpact.solver._scalarize import Unsupported, scalarize


def _materials():
    """Every distinct material of the built-in variants, and the brain capped (auto cap)."""
    seen = {}
    for variant in ("he", "mullins", "lvhe"):
        for region, m in head_variant(variant).items():
            if not getattr(m, "rigid", False):
                seen.setdefault(repr(m), (f"{variant}:{region}", m))
    capped, _ = cap_wave_speed(head_variant("mullins"), 325.17)
    for region in ("white_matter", "csf"):
        seen.setdefault(repr(capped[region]), (f"mullins:{region} capped", capped[region]))
    return list(seen.values())


MATERIALS = _materials()


def _both(material, dtype, n=64, seed=0, uniform_dt=False):
    rng = np.random.default_rng(seed)
    F = np.eye(3)[:, :, None] + 0.1 * rng.standard_normal((3, 3, n))
    assert np.all(np.linalg.det(np.moveaxis(F, -1, 0)) > 0.5)
    F = jnp.asarray(F, dtype)
    st = material.init_state((n,), dtype)
    dt = jnp.full(() if uniform_dt else (n,), 1e-6, dtype)  # the solver passes one dt

    def point(F, s, dt):
        return material.stress(F, s, dt)

    ex = (
        jax.ShapeDtypeStruct((3, 3), F.dtype),
        jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), st),
        jax.ShapeDtypeStruct((), F.dtype),
    )
    fast = scalarize(point, ex, n, name=type(material).__name__)
    ref = jax.vmap(point, in_axes=(2, 0, None if uniform_dt else 0), out_axes=(2, 0))
    # two calls, the second from the updated state (Mullins memory, Prony history)
    P_ref, s_ref = ref(F, st, dt)
    P_ref, s_ref = ref(1.1 * F, s_ref, dt)
    st_t = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), st)
    P, s1 = jax.jit(fast)(F, st_t, dt)
    P, s1 = jax.jit(fast)(1.1 * F, s1, dt)
    return P_ref, s_ref, P, jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, -1, 0), s1)


@pytest.mark.parametrize("uniform_dt", [False, True], ids=["dt-per-point", "one-dt"])
@pytest.mark.parametrize(("label", "material"), MATERIALS, ids=[m[0] for m in MATERIALS])
def test_scalarised_stress_equals_vmap(label, material, dtype, uniform_dt):
    P_ref, s_ref, P, s = _both(material, dtype, uniform_dt=uniform_dt)
    eps = np.finfo(dtype).eps
    scale = float(jnp.max(jnp.abs(P_ref)))
    assert scale > 0
    np.testing.assert_allclose(np.asarray(P), np.asarray(P_ref), rtol=0, atol=200 * eps * scale)
    # the state (Mullins W_max, η; Prony histories) to 1000 eps: η = 1 − erf((W_max − W)/m)/r
    # takes a difference of two energies, which the two orders of summation round apart
    # (measured 250 eps in float32, 370 eps in float64, 2–5 of 64 points). The dissipated
    # energy density accumulates such differences: its error is relative to the energy
    # densities (W_max), not to its own value (≈ 1e-11 J/m³ of noise on first loading).
    fields = getattr(s_ref, "_fields", ())
    energy = float(jnp.max(jnp.abs(s_ref.w_max))) if "w_max" in fields else 0.0
    for name, a, b in zip(fields or range(len(s_ref)), s, s_ref, strict=True):
        sb = max(float(jnp.max(jnp.abs(b))), 1.0)
        if name == "dissipated":
            sb = max(sb, energy)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1000 * eps * sb)


def test_a_primitive_without_a_rule_warns_once_and_raises_for_the_vmap_fallback():
    def point(F):
        return jnp.sort(F.ravel()).reshape(3, 3)  # 'sort' has no rule

    ex = (jax.ShapeDtypeStruct((3, 3), jnp.float32),)
    with pytest.warns(RuntimeWarning, match="sort"), pytest.raises(Unsupported):
        scalarize(point, ex, 4, name="SortingMaterial")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second time: no warning
        with pytest.raises(Unsupported):
            scalarize(point, ex, 4, name="SortingMaterial")


@pytest.mark.parametrize(("label", "material"), MATERIALS, ids=[m[0] for m in MATERIALS])
def test_the_compiled_stress_does_no_more_arithmetic_than_vmap(label, material):
    """XLA:CPU fuses each output component (the nine of a stress, each internal variable)
    with all it depends on, so a value several of them share was recomputed in each: the
    scalarised viscoelastic stress did 4.7x the flops of the vmap one, a neo-Hookean 2.9x.
    The scalariser now stores such values first (XLA's own count, float32, one dt)."""
    if jax.default_backend() != "cpu":
        pytest.skip("the stored stages are a CPU measure")
    n, f32 = 512, jnp.float32
    st = material.init_state((n,), f32)

    def point(F, s, dt):
        return material.stress(F, s, dt)

    ex = (
        jax.ShapeDtypeStruct((3, 3), f32),
        jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), st),
        jax.ShapeDtypeStruct((), f32),
    )
    fast = scalarize(point, ex, n)
    F, dt = jnp.ones((3, 3, n), f32), f32(1e-6)
    st_t = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), st)

    def flops(f, *args):
        return jax.jit(f).lower(*args).compile().cost_analysis()["flops"] / n

    ours = flops(fast, F, st_t, dt)
    ref = flops(jax.vmap(point, in_axes=(2, 0, None), out_axes=(2, 0)), F, st, dt)
    assert ours <= 1.1 * ref, (ours, ref)
