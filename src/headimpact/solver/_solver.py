"""The explicit solver object: init, step, advance, cycle fields, checkpoints."""

from __future__ import annotations

import hashlib
import math
import numbers
import os
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from headimpact.errors import CheckpointError, InputError, ParameterError
from headimpact.geometry import REGION_NAME, HexMesh
from headimpact.materials import auto_wave_speed_cap, cap_wave_speed
from headimpact.precision import as_dtype
from headimpact.solver import _kernel as kern
from headimpact.solver._loop import run_chunks
from headimpact.solver._model import build_model
from headimpact.solver._state import (
    SolverState,
    check_state,
    state_from_dict,
    state_to_dict,
)
from headimpact.solver._step import (
    KINEMATICS,
    Physics,
    element_state,
    internal_force,
    make_step,
    record,
)
from headimpact.solver._timestep import (
    DEFAULT_SAFETY,
    FIXED_STEP_SAFETY,
    element_eigenvalues,
    max_eigenvalue,
    stable_step,
)
from headimpact.solver.elements import DEFAULT_ELEMENT, make_element

__all__ = ["Solver", "ORDER_KEY"]

#: The checkpoint entry (:meth:`Solver.state_to_dict`) naming the solver's element order.
ORDER_KEY = "element_order_sha256"


def compiler_options() -> dict[str, bool]:
    """XLA options of the time-step kernels: CPU fast math with IEEE semantics kept.

    ``xla_cpu_enable_fast_math`` lets LLVM reassociate and contract (FMA) the
    element loops, 17 % faster per step on this 2-core CPU (benchmarks/NOTES.md);
    NaN/Inf handling, division and the math functions stay exact (the
    ``honor_*`` options), so the instability checks still see a NaN. The GPU
    compiler ignores the CPU options. ``HEADIMPACT_FAST_MATH=0`` turns it off.
    """
    if os.environ.get("HEADIMPACT_FAST_MATH", "1") == "0":
        return {}
    return {
        "xla_cpu_enable_fast_math": True,
        "xla_cpu_fast_math_honor_nans": True,
        "xla_cpu_fast_math_honor_infs": True,
        "xla_cpu_fast_math_honor_division": True,
        "xla_cpu_fast_math_honor_functions": True,
    }


def split_time(t: float, dtype) -> np.ndarray:
    """Time ``t`` (s, float64) as a two-part sum (hi, lo) in ``dtype``, hi + lo = t to ~eps²."""
    hi = dtype.type(t)
    return np.array([hi, dtype.type(t - float(hi))], dtype)


def _check_kinematics(kinematics: Any) -> None:
    if kinematics is None:
        return
    if not callable(getattr(kinematics, KINEMATICS[0], None)):
        raise ParameterError(
            "kinematics",
            type(kinematics).__name__,
            "an object with angular_velocity(t) (and optionally linear_acceleration(t))",
            "see headimpact.loading (Sequence, single_axis, read_kinematics_csv)",
        )


def _wave_speed_cap(materials: Mapping, cap: Any) -> float | None:
    """The cap in m/s: ``None`` (no cap), ``"auto"`` (the membranes' c_d) or a speed > 0."""
    if cap is None:
        return None
    if isinstance(cap, str) and cap == "auto":
        return auto_wave_speed_cap(materials)
    speed = isinstance(cap, numbers.Real) and not isinstance(cap, bool)
    if speed and math.isfinite(cap) and cap > 0:
        return float(cap)
    raise ParameterError(
        "wave_speed_cap",
        cap,
        "None (no cap), 'auto' (the membranes' dilatational speed) or a speed > 0 in m/s",
        "a study file's wave_speed_cap_m_s = 0 (off) / -1 (auto) is translated by the study; "
        "here pass None or 'auto'",
    )


def _materials_for(materials: Mapping, wave_speed_cap: Any) -> tuple[Mapping, dict, float | None]:
    """Materials after the wave-speed cap (:func:`_wave_speed_cap`), the report and the cap."""
    cap = _wave_speed_cap(materials, wave_speed_cap)
    if cap is None:
        return materials, {}, None
    capped, report = cap_wave_speed(materials, cap)
    return capped, report, cap


def _check_options(frame, adaptive, dt, safety, output_interval, kinematics):
    """Validated (adaptive, safety): a given ``dt`` fixes the step; safety defaults by mode."""
    if frame not in ("skull", "inertial"):
        raise ParameterError("frame", frame, "'skull' or 'inertial'")
    adaptive = bool(adaptive) and dt is None
    if safety is None:
        safety = DEFAULT_SAFETY if adaptive else FIXED_STEP_SAFETY
    if not (0 < safety <= 1):
        raise ParameterError("safety", safety, "0 < safety ≤ 1")
    if not (output_interval > 0):
        raise ParameterError("output_interval", output_interval, "> 0 s")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ParameterError("dt", dt, "a step > 0 in s, or None (the stable step)")
    _check_kinematics(kinematics)
    return adaptive, float(safety)


def _check_maxima_interval(interval: Any) -> float:
    ok = isinstance(interval, numbers.Real) and not isinstance(interval, bool)
    if not (ok and math.isfinite(interval) and 0.0 <= interval <= 1.0):
        raise ParameterError(
            "maxima_interval", interval,
            "0 (running maxima over every step) or a frame interval 0 < Δ ≤ 1 s",
            "a study file's solver.maxima_interval_ms is in ms (e.g. 0.1, 1 or 5)",
        )  # fmt: skip
    return float(interval)


def _driven_dofs(mesh: HexMesh, frame: str, prescribed, fixed_dofs) -> tuple[np.ndarray, ...]:
    """Driven dofs (n_nodes, 3) (prescribed, and the skull in the inertial frame) and all fixed."""
    driven = np.zeros((mesh.n_nodes, 3), bool)
    if prescribed is not None:
        driven |= np.asarray(prescribed[0], bool)
    if frame == "inertial":
        driven[mesh.skull_nodes] = True
    fixed = driven if fixed_dofs is None else (np.asarray(fixed_dofs, bool) | driven)
    return driven, fixed


class Solver:
    """Explicit dynamics of a hexahedral head mesh with a rigid, moving skull.

    See the package docstring of :mod:`headimpact.solver` for the full description.
    The options a study sets most:

    Parameters
    ----------
    element : str or Element
        The hexahedron formulation: a name of :data:`~headimpact.solver.ELEMENTS`
        (``"c3d8r"``, ``"hex8-as"``, ``"hex8-sri"``) or an instance, e.g.
        ``C3D8R(hourglass=0.05)`` or ``make_element(name, **options)``.
    safety : float, optional
        Factor on the critical step, 0 < s ≤ 1 (default 0.8 adaptive, 0.6 fixed).
    dt, adaptive : float or None, bool
        A fixed step in s, or None and the adaptive (default) or fixed stable step.
    wave_speed_cap : None, "auto" or float
        None: off; ``"auto"``: the membranes' dilatational speed; a speed > 0 in m/s.
    power_iterations : int
        Lanczos steps of the critical-frequency estimate.
    maxima_interval : float
        s. 0 (default): the per-element running maxima (CMPS, CMPSR, and the CSDM
        and CSRDM taken from them) cover every step. > 0: they are taken from
        frames at the multiples of this interval only, as from the field output of
        a commercial solver (Abaqus writes frames every 0.1–5 ms); schemes that
        sample differently should not be compared (Zhou et al. 2023, Brain
        Multiphysics 4:100073, doi:10.1016/j.brain.2023.100073).
    """

    def __init__(
        self,
        mesh: HexMesh,
        materials: Mapping,
        kinematics: Any = None,
        *,
        dtype: Any = None,
        frame: str = "skull",
        center: Any = None,
        element: Any = DEFAULT_ELEMENT,
        bulk_viscosity: tuple[float, float] = (0.06, 1.2),
        safety: float | None = None,
        dt: float | None = None,
        adaptive: bool = True,
        wave_speed_cap: Any = None,
        output_interval: float = 5e-4,
        fixed_dofs: np.ndarray | None = None,
        prescribed: tuple[np.ndarray, Callable] | None = None,
        power_iterations: int = 100,
        maxima_interval: float = 0.0,
    ) -> None:
        self.adaptive, self.safety = _check_options(
            frame, adaptive, dt, safety, output_interval, kinematics
        )
        self.maxima_interval = _check_maxima_interval(maxima_interval)
        self.element = make_element(element)
        self.dtype = as_dtype(dtype)
        self.mesh = mesh
        materials, self.material_report, self.wave_speed_cap = _materials_for(
            materials, wave_speed_cap
        )
        driven, fixed = _driven_dofs(mesh, frame, prescribed, fixed_dofs)
        self.model = build_model(
            mesh, materials, self.dtype, self.element, center=center, fixed_dofs=fixed
        )
        self.arrays = jax.device_put(self.model.arrays)
        self._driven = jnp.asarray(driven.T, self.dtype)
        fn = None
        if prescribed is not None:
            mask = jnp.asarray(prescribed[0], self.dtype)
            fn = lambda t: prescribed[1](t) * mask  # noqa: E731
        b1, b2 = (float(b) for b in bulk_viscosity)
        brain = np.flatnonzero(self.model.arrays.brain)
        self._brain_idx = jnp.asarray(brain if len(brain) else np.arange(len(self.model.order)))
        self._set_step(power_iterations, b1, dt, output_interval)
        self.physics = Physics(
            self.model.groups,
            self.model.element,
            kinematics,
            fn,
            frame,
            (b1, b2),
            self.dtype,
            maxima_every_step=self.maxima_interval == 0.0,
        )
        self.noise_energy = self._noise_energy()
        self._compile()

    # -- construction helpers ----------------------------------------------------
    def _set_step(self, power_iterations: int, b1: float, dt, output_interval: float) -> None:
        """Critical, stable and output-grid steps of the undeformed model (s)."""
        lam = max_eigenvalue(self.model.element, self.arrays, power_iterations)
        self.omega_max = math.sqrt(lam)
        self._element_bound = None  # each element's ω_e² / ω_max², when first needed
        self._largest_memo = None  # (u, (max_e r_e, element)) of the last state asked
        self.dt_critical = stable_step(lam, 1.0, b1)
        self.dt_stable = self.safety * self.dt_critical
        step = self.dt_stable if dt is None else float(dt)
        self.steps_per_output = max(1, math.ceil(output_interval / step * (1 - 1e-12)))
        #: the step of the undeformed model on the output grid (the step throughout if fixed)
        self.dt = output_interval / self.steps_per_output
        self.output_interval = output_interval

    def _compile(self) -> None:
        """The jitted chunk, fields, stiffening and force of this model (compiled on first use)."""
        self._step = make_step(self.physics, self._driven)
        self._chunk = jax.jit(self._run_chunk, compiler_options=compiler_options())
        self._steps = jax.jit(self._run_steps, compiler_options=compiler_options())
        self._fields = jax.jit(_strain_fields)
        self._F = jax.jit(lambda arr, u, v, dt: element_state(arr, u, v, dt)[2])

        def ratios(arr, u):
            H = element_state(arr, u, u, 0.0)[1]
            return self.model.element.stiffening(arr.element, arr.B, H, arr.tension)

        def weighted(arr, bound, u):
            # each element's own ω_e² (over ω_max²) times its r_e: max_e r_e ω_e² / ω_max²,
            # the element eigenvalue inequality's bound on the deformed mesh's growth
            return jnp.max(ratios(arr, u) * bound), jnp.argmax(ratios(arr, u) * bound)

        self._max_ratio = jax.jit(lambda arr, u: (jnp.max(ratios(arr, u)),
                                                  jnp.argmax(ratios(arr, u))))  # fmt: skip
        self._weighted = jax.jit(weighted)

        self._force = jax.jit(
            lambda arr, s: internal_force(self.physics, arr, s.u, s.v, s.material, s.dt)[0]
        )

    def _material_init(self):
        nq = self.element.n_points
        return tuple(
            g.material.init_state((nq * (g.stop - g.start),), self.dtype) for g in self.model.groups
        )

    def _noise_energy(self) -> float:
        """Stored energy of a strain of ~30 eps in every element: what rounding alone shows."""
        lame = np.asarray(self.model.arrays.lame, float)
        stiff = lame[0] + 2.0 * lame[1]
        V = np.asarray(self.model.arrays.volume, float)
        eps = float(np.finfo(self.dtype).eps)
        return float(np.sum(V * stiff) * (30.0 * eps) ** 2)

    def _run_steps(self, arr, state, n, dt):
        hi, lo = state.time[0], state.time[1]

        def body(i, s):
            return self._step(arr, s, hi + (lo + i.astype(dt.dtype) * dt), dt)

        return jax.lax.fori_loop(0, n, body, state)

    def _run_chunk(self, arr, state, n, dt):
        # n steps, then the record of the state reached, whose kinetic energy needs the
        # velocity of one trial step beyond it: n + 1 passes of ONE step body, the last
        # taken for its velocity only (its state is not kept). A trial step written after
        # the loop compiled the step's force a second time (≈ 25 % of the chunk's compile
        # time, the largest part of the test suite's cost), for the same arithmetic.
        hi, lo = state.time[0], state.time[1]
        shape = jax.eval_shape(lambda s: record(self.physics, arr, s, self._brain_idx, s.v),
                               state)  # fmt: skip
        rec0 = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shape)

        def body(i, carry):
            s, rec = carry
            new = self._step(arr, s, hi + (lo + i.astype(dt.dtype) * dt), dt)
            last = i == n
            rec = jax.lax.cond(last, lambda: record(self.physics, arr, s, self._brain_idx, new.v),
                               lambda: rec)  # fmt: skip
            s = jax.tree.map(lambda a, b: jnp.where(last, a, b), s, new)
            return s, rec

        state, rec = jax.lax.fori_loop(0, n + 1, body, (state, rec0))
        rec["e_start"] = state.e_start
        return state, rec

    def run_chunk(self, state: SolverState, n: int, dt) -> tuple[SolverState, dict]:
        """``n`` steps of length ``dt`` (s) from ``state``; the record at the end.

        The state's ``time`` is not advanced here (see :meth:`set_time`); use
        :meth:`advance` for runs.
        """
        return self._chunk(self.arrays, state, np.int32(n), self.dtype.type(dt))

    def run_steps(self, state: SolverState, n: int, dt) -> SolverState:
        """:meth:`run_chunk` without its record: ``n`` steps between two sampled frames."""
        return self._steps(self.arrays, state, np.int32(n), self.dtype.type(dt))

    def sample_maxima(self, state: SolverState) -> SolverState:
        """``state`` with its running maxima (CMPS, CMPSR) raised to its current values.

        The frame of a run with ``maxima_interval`` > 0 (the loop calls it at the
        frame times); a no-op for the maxima of an every-step run.
        """
        mps, mpsr, _ = self._fields(self.arrays, state.u, state.v, state.dt)
        return state._replace(cmps=jnp.maximum(state.cmps, mps),
                              cmpsr=jnp.maximum(state.cmpsr, mpsr))  # fmt: skip

    def strain_fields(self, state: SolverState) -> dict[str, np.ndarray]:
        """Current ``mps`` and ``mpsr`` (1/s) of every element, original order (NaN rigid).

        The values a frame of :meth:`sample_maxima` takes (element-mean F; the
        strain rate at the last half step).
        """
        mps, mpsr, _ = self._fields(self.arrays, state.u, state.v, state.dt)
        return {"mps": self._to_original(mps), "mpsr": self._to_original(mpsr)}

    def set_time(self, state: SolverState, t: float) -> SolverState:
        """``state`` with its time set to ``t`` (s, float64)."""
        return state._replace(time=jnp.asarray(split_time(t, self.dtype)))

    def stiffening(self, state: SolverState, ahead: float = 0.0) -> float:
        """How much the critical frequency² of ``state`` may exceed the undeformed mesh's (≥ 1).

        Each element's own ratio r_e (:meth:`Element.stiffening`): its critical
        frequency² grows by this factor when it is compressed or sheared. The growth is the
        smaller of two bounds: max_e r_e (every element stiffened like the stiffest), and
        max_e r_e ω_e² / ω_max² with each element's own undeformed ω_e²
        (:attr:`element_bound`) over the assembled one
        (the element eigenvalue inequality), evaluated once max_e r_e reaches 2. The second
        is the smaller where a soft element stiffens: a sheared row of a resolved CSF
        layer, whose ω_e² is a small part of the brain's, no longer shortens the brain's
        step. Both bound the undamped frequency; they hold for the damped step because the
        bulk viscosity's damping ratio is √3 b₁ in every element's dilatational mode
        (its current length, :func:`~headimpact.solver._kernel.bulk_viscous_length`; with
        the reference V^{1/3} a compressed thin CSF row reached ξ ≈ 2–7, and the faired
        4 mm head diverged under the second bound). With
        ``ahead`` = τ (s) it is the ratio at the displacement extrapolated τ ahead,
        u + τ v: what the loop uses to bound a chunk's step by the stiffening at its
        end (:func:`~headimpact.solver._loop.run_chunks`).
        """
        return self._stiffening_of(state.u, state.v, ahead)

    def largest_ratio(self, state: SolverState) -> float:
        """max_e r_e of ``state``: the largest element stiffening ratio (1 undeformed).

        The step's growth bound (:meth:`stiffening`) is at most this; the loop bounds a
        chunk by its extrapolated end where this is large (``_loop._bounded_end``).
        """
        return float(self._largest(state.u)[0])

    def _largest(self, u) -> tuple[float, int]:
        """(max_e r_e, its element in the solver's order) of the displacement ``u``.

        The last answer is kept with its array: the loop asks :meth:`stiffening` and
        :meth:`largest_ratio` of the same state at every chunk's start (one pass over the
        elements instead of two; a JAX array is immutable, so the same object has the
        same values).
        """
        memo = self._largest_memo
        if memo is not None and memo[0] is u:
            return memo[1]
        r_max, k = (x.item() for x in self._max_ratio(self.arrays, u))
        self._largest_memo = (u, (float(r_max), int(k)))
        return self._largest_memo[1]

    def _stiffening_of(self, u, v=None, ahead: float = 0.0) -> float:
        if v is not None and ahead != 0.0:
            u = u + self.dtype.type(ahead) * v
        return self._growth(u)[0]

    #: Below this largest ratio the element-by-element bound is not evaluated: max_e r_e is
    #: then the growth (the bound could shorten the step by at most √2 less). It keeps a
    #: solver that never stiffens from compiling the element eigenvalues at all.
    _WEIGHTED_FROM = 2.0

    def _growth(self, u) -> tuple[float, int]:
        """(growth bound of :meth:`stiffening`, the element in the solver's order that sets it)."""
        r_max, k = self._largest(u)
        if r_max < self._WEIGHTED_FROM:
            return float(r_max), int(k)
        w, kw = (x.item() for x in self._weighted(self.arrays, self.element_bound, u))
        return (float(w), int(kw)) if w < r_max else (float(r_max), int(k))

    @property
    def element_bound(self):
        """Each element's own undeformed ω_e² over the assembled ω_max², (n_el,) (computed once).

        ω_e² is the largest eigenvalue of the element's M_e⁻¹K_e with its own lumped mass
        (:func:`~headimpact.solver._timestep.element_eigenvalues`); by the element eigenvalue
        inequality max_e ω_e² ≥ ω_max², so the largest entry is ≥ 1 (up to the estimates).
        """
        if self._element_bound is None:
            lam_e = element_eigenvalues(self.model.element, self.arrays, self.model.element_mass)
            self._element_bound = jnp.asarray(lam_e / self.omega_max**2, self.dtype)
        return self._element_bound

    @property
    def element_bound_ratio(self) -> float:
        """max_e ω_e² / ω_max²: how far the element-by-element bound lies above the mesh's."""
        return float(jnp.max(self.element_bound))

    def step_size(self, stiffening: float = 1.0) -> float:
        """Stable step in s for a state whose largest element stiffening ratio is ``stiffening``.

        Adaptive: ``safety × dt_critical / √max(1, stiffening)`` (``stiffening`` the growth
        bound of :meth:`stiffening`); fixed: :attr:`dt`.
        """
        if not self.adaptive:
            return self.dt
        return self.dt_stable / np.sqrt(min(max(float(stiffening), 1.0), 1e6))

    @property
    def n_elements(self) -> int:
        """Number of deformable (evaluated) elements."""
        return len(self.model.order)

    def info(self) -> dict:
        """Step size, stability estimate, element, effective moduli and model sizes."""
        h = self.model.characteristic_length
        c = np.asarray(self.model.arrays.rho_c)[:, 1]
        return {
            "dt": self.dt,
            "dt_stable": self.dt_stable,
            "dt_critical": self.dt_critical,
            "adaptive_step": self.adaptive,
            "safety": self.safety,
            "omega_max": self.omega_max,
            # None until a state stiffened past _WEIGHTED_FROM (the bound was not needed)
            "element_bound_ratio": None
            if self._element_bound is None
            else self.element_bound_ratio,
            "dt_over_h_c_min": self.dt / float(np.min(h / c)),
            "steps_per_output": self.steps_per_output,
            "n_elements": self.n_elements,
            "n_nodes": self.mesh.n_nodes,
            "uniform_gradients": self.model.uniform,
            "uniform_elements": self.model.n_uniform,
            "element": self.element.name,
            "stabilisation": self.element.stabilisation,
            "frame": self.physics.frame,
            "dtype": self.dtype.name,
            "groups": [(g.regions, type(g.material).__name__) for g in self.model.groups],
            "wave_speed_cap": self.wave_speed_cap,
            "maxima_interval": self.maxima_interval,
            "materials": {r: m.as_dict() for r, m in self.material_report.items()},
        }

    # -- state -------------------------------------------------------------------
    def init(self, u0: np.ndarray | None = None, v0: np.ndarray | None = None) -> SolverState:
        """Initial state at t = 0: at rest and undeformed unless ``u0``, ``v0`` are given.

        ``u0``, ``v0`` (n_nodes, 3) are in the solve frame (relative to the skull in the default
        skull frame), m and m/s.
        """
        n = self.mesh.n_nodes
        f = self.dtype

        def node_field(x):
            if x is None:
                return jnp.zeros((3, n), f)
            x = np.asarray(x, float)
            if x.shape != (n, 3):
                raise InputError(f"initial field must have shape ({n}, 3), got {x.shape}")
            return jnp.asarray(x.T, f)

        zero = jnp.zeros((), f)
        u = node_field(u0)
        s = SolverState(
            step=jnp.zeros((), jnp.int32),
            time=jnp.zeros(2, f),
            dt=jnp.asarray(self.step_size(self._stiffening_of(u)), f),
            u=u,
            v=node_field(v0),
            material=self._material_init(),
            cmps=jnp.zeros(self.n_elements, f),
            cmpsr=jnp.zeros(self.n_elements, f),
            e_bulk_viscous=zero,
            w_external=zero,
            w_internal=zero,
            w_external_abs=zero,
            e_start=zero,
            rotation=jnp.asarray([1.0, 0.0, 0.0, 0.0], f),
            translation=jnp.zeros((2, 3), f),
        )
        s = self._half_step_back(s)
        rec = self.run_chunk(s, 0, s.dt)[1]
        stored = float(rec["kinetic"]) + float(rec["internal"]) + float(rec["hourglass"])
        return self.reset_cycle(s._replace(e_start=jnp.asarray(stored, f)))

    def _half_step_back(self, s: SolverState) -> SolverState:
        """Central differences carry v at t − dt/2: set it to v(t) − ½ dt a(t).

        So a body released from rest really is at rest at time t (energy exact to
        O(dt²)); ``s.v`` holds v(t) on entry.
        """
        dv = self.run_chunk(s, 1, s.dt)[0].v - s.v  # reuses the loop's compile
        return s._replace(v=s.v - 0.5 * self.arrays.free * dv)

    def reset_cycle(self, state: SolverState) -> SolverState:
        """Start a new cycle window: running maxima restart from the current values."""
        mps, mpsr, _ = self._fields(self.arrays, state.u, state.v, state.dt)
        return state._replace(cmps=mps, cmpsr=mpsr)

    def settle(self, state: SolverState) -> SolverState:
        """The brain brought to rest in the skull: u = 0, v(t) = 0, material memory kept.

        The limit of a long rest in which all motion relative to the skull has
        decayed (the paper's premise for its 200 ms rest: strains below 10 % of
        peak). Each material's ``at_rest(state)`` gives its state undeformed after
        that rest (Mullins: W_max kept, η and φ at W = 0; Prony: branches relaxed).
        Time, running maxima and the accumulated energies are unchanged; the
        kinetic and stored energy the brain still held is simply gone from the next
        record (not dissipation). Skull frame only: in the inertial frame the
        skull's own displacement is u.
        """
        if self.physics.frame != "skull":
            raise ParameterError(
                "frame", self.physics.frame, "'skull' (settle needs u relative to the skull)"
            )
        material = tuple(
            g.material.at_rest(st) for g, st in zip(self.model.groups, state.material, strict=True)
        )
        rest = state._replace(
            u=jnp.zeros_like(state.u),
            v=jnp.zeros_like(state.v),
            material=material,
            dt=jnp.asarray(self.step_size(1.0), self.dtype),
        )
        return self._half_step_back(rest)

    def recover(self, state: SolverState, interval_s: float, complete: bool = False) -> SolverState:
        """The material memory after ``interval_s`` seconds of real rest (a settled state).

        Each material's ``recover(state, interval_s)`` where a model has one
        (Mullins: W_max fades by its recovery law); ``complete=True`` returns every
        material to its intact initial state instead (the reference brain of an
        impact). Call it on a state from :meth:`settle`: at u = 0 the internal forces
        vanish for any material state, so u, v and time are kept as they are.
        """
        if complete:
            material = self._material_init()
        else:
            material = tuple(
                g.material.recover(st, interval_s) if hasattr(g.material, "recover") else st
                for g, st in zip(self.model.groups, state.material, strict=True)
            )
        return state._replace(material=material)

    def adopt(self, state: SolverState) -> SolverState:
        r"""A state of another solver of the same model (e.g. a smaller safety) continued here.

        The state carries its time and its last step, and every step integrates
        the velocity over the mean of the last and the next step, so a run may
        change its step at any time: the state is returned unchanged, checked to
        belong to this model (:class:`~headimpact.errors.CheckpointError` if not).
        """
        return check_state(self._template(), state)

    def step(self, state: SolverState, dt: float | None = None) -> SolverState:
        """Advance one step of length ``dt`` (default :attr:`dt`); use :meth:`advance` for runs."""
        dt = self.dt if dt is None else float(dt)
        new = self.run_chunk(state, 1, dt)[0]
        return self.set_time(new, state.t() + float(self.dtype.type(dt)))

    def time(self, state: SolverState) -> float:
        """Simulated time of ``state`` in s."""
        return state.t()

    def state_to_dict(self, state: SolverState) -> dict[str, np.ndarray]:
        """Checkpoint form of ``state``: a flat dict of numpy arrays.

        It names the solver's element order (:data:`ORDER_KEY`, a digest): per-element
        and per-point arrays are in that order, which depends on the mesh, the
        materials and how the solver sorts them.
        """
        return {**state_to_dict(state), ORDER_KEY: self._order_digest()}

    def state_from_dict(self, data: Mapping[str, np.ndarray]) -> SolverState:
        """Inverse of :meth:`state_to_dict` (bit for bit).

        A state in another element order is a :class:`CheckpointError`. One without the
        digest (written before headimpact sorted a mesh into gradient blocks) is in the
        order of a model that is not split, so it is refused only on a split model.
        """
        have = data.get(ORDER_KEY)
        if (have is None and self.model.split) or (
            have is not None and not np.array_equal(np.asarray(have), self._order_digest())
        ):
            raise CheckpointError(
                "the checkpoint's solver state is in another element order than this run's "
                f"({self.model.n_uniform} of {self.n_elements} elements on the uniform-gradient "
                "path): it was written by another headimpact version or mesh; run this study "
                "again without --resume (or with the version that wrote it)"
            )
        return state_from_dict(self._template(), {k: v for k, v in data.items() if k != ORDER_KEY})

    def _order_digest(self) -> np.ndarray:
        h = hashlib.sha256(np.ascontiguousarray(self.model.order, np.int64).tobytes())
        return np.frombuffer(h.digest(), np.uint8).copy()

    def _template(self) -> SolverState:
        """A state of this model's structure (shapes, dtypes) without running anything."""
        f, n = self.dtype, self.mesh.n_nodes
        zero = jnp.zeros((), f)
        return SolverState(
            step=jnp.zeros((), jnp.int32), time=jnp.zeros(2, f), dt=zero,
            u=jnp.zeros((3, n), f), v=jnp.zeros((3, n), f), material=self._material_init(),
            cmps=jnp.zeros(self.n_elements, f), cmpsr=jnp.zeros(self.n_elements, f),
            e_bulk_viscous=zero, w_external=zero, w_internal=zero, w_external_abs=zero,
            e_start=zero, rotation=jnp.zeros(4, f), translation=jnp.zeros((2, 3), f),
        )  # fmt: skip

    # -- outputs -----------------------------------------------------------------
    def _to_original(self, x: np.ndarray, fill: float = np.nan) -> np.ndarray:
        out = np.full(self.model.n_elements_total, fill, dtype=np.asarray(x).dtype)
        out[self.model.order] = np.asarray(x)
        return out

    def element_volumes(self) -> np.ndarray:
        """Reference volume of every element of the mesh in m³, original order (rigid: 0)."""
        return self._to_original(np.asarray(self.arrays.volume, float), fill=0.0)

    def _point_mean(self, g, x) -> np.ndarray:
        """Volume-weighted mean over an element's points of a group's point values."""
        x = np.asarray(x, float)
        nq, n = self.element.n_points, g.stop - g.start
        if nq == 1:
            return x
        Vp = np.asarray(self.model.element.point_volumes(self.arrays.element, self.arrays.volume))
        w = np.stack([Vp[q * self.n_elements + g.start : q * self.n_elements + g.stop]
                      for q in range(nq)])  # fmt: skip
        return np.sum(w * x.reshape(nq, n), axis=0) / np.sum(w, axis=0)

    def cycle_fields(self, state: SolverState) -> dict[str, np.ndarray]:
        """Per-element fields of the current cycle, original element order (NaN for rigid).

        Keys: ``cmps`` (max principal log strain of the element-mean F), ``cmpsr``
        (max principal strain rate, 1/s), ``mps`` (current), ``eta`` (softening at
        the last step, volume mean over the element's points, 1 where undamaged)
        and ``wdev_max`` (W_dev,max in J/m³, point mean, 0 without damage).
        """
        mps, mpsr, _ = self._fields(self.arrays, state.u, state.v, state.dt)
        # the running maxima cover steps 0 … n−1; include the current state n
        out = {
            "cmps": self._to_original(jnp.maximum(state.cmps, mps)),
            "cmpsr": self._to_original(jnp.maximum(state.cmpsr, mpsr)),
            "mps": self._to_original(mps),
        }
        eta = np.ones(self.n_elements, self.dtype)
        wmax = np.zeros(self.n_elements, self.dtype)
        for g, st in zip(self.model.groups, state.material, strict=True):
            soft = g.material.softening(st)
            if soft is not None:
                eta[g.start : g.stop] = self._point_mean(g, soft[0])
                wmax[g.start : g.stop] = self._point_mean(g, soft[1])
        out["eta"] = self._to_original(eta)
        out["wdev_max"] = self._to_original(wmax)
        return out

    def deformation_gradient(self, state: SolverState) -> np.ndarray:
        """Element-mean deformation gradient F = I + ∂u/∂X, (n_elements_total, 3, 3).

        Original element order, in the solve frame (skull frame by default, where
        the rigid head rotation is absent); NaN for rigid (skull) elements.
        """
        F = np.moveaxis(np.asarray(self._F(self.arrays, state.u, state.v, state.dt)), 2, 0)
        out = np.full((self.model.n_elements_total, 3, 3), np.nan, dtype=F.dtype)
        out[self.model.order] = F
        return out

    def internal_force(self, state: SolverState) -> np.ndarray:
        """Internal nodal force (n_nodes, 3) in N at ``state`` (e.g. reactions)."""
        return np.asarray(self._force(self.arrays, state)).T

    # -- time loop ---------------------------------------------------------------
    def advance(
        self,
        state: SolverState,
        t_end: float,
        progress: Callable | bool | None = None,
        on_output: Callable[[SolverState], dict] | None = None,
    ) -> tuple[SolverState, dict[str, np.ndarray]]:
        """Run to ``t_end`` (s) in chunks of one output interval; return state and history.

        ``on_output(state) -> dict`` adds quantities of the state at every output
        time to the history (e.g. a strain sampler).
        """
        if t_end < state.t() - 1e-9 * self.dt:
            raise ParameterError("t_end", t_end, f"≥ the current time {state.t()} s")
        return run_chunks(self, state, float(t_end), progress, on_output)

    def stiffest_element(self, state: SolverState) -> tuple[int, str]:
        """The element (original index) whose stiffening ratio sets the step, and its region."""
        k = self._growth(state.u)[1]
        return int(self.model.order[k]), REGION_NAME.get(int(self.model.region[k]), "?")

    def worst_element(self, state: SolverState) -> tuple[int, str]:
        """The element (original index) with the largest |∂u/∂X| in ``state`` and its region.

        A non-finite gradient counts as the largest. In a state that is NaN over a
        region this is the region's first element in the solver's order, not where
        the blow-up began: :func:`~headimpact.solver._loop.run_chunks` names the
        stiffest element of the last good state beside it.
        """
        size = np.asarray(self._fields(self.arrays, state.u, state.v, state.dt)[2])
        size = np.where(np.isfinite(size), size, np.inf)
        k = int(np.argmax(size))
        return int(self.model.order[k]), REGION_NAME.get(int(self.model.region[k]), "?")


def _strain_fields(arr, u, v, dt):
    """Current MPS, MPSR and max |∂u/∂X| per element (sorted order)."""
    _, H, _, _, _, L = element_state(arr, u, v, dt)
    size = jnp.max(jnp.abs(H).reshape(9, -1), axis=0)
    return kern.log_strain_max(H), kern.strain_rate_max(L), size
