r"""Explicit dynamics of hexahedral head meshes with a rigid, moving skull.

Formulation
-----------
- Elements: total-Lagrangian 8-node hexahedra behind one protocol,
  :class:`~headimpact.solver.elements.Element` (``Solver(element=...)``: a name
  or an instance). Each element owns its reference data, quadrature,
  stabilisation (forces, energy and its kind, ``Element.stabilisation``) and its
  stiffness bound for the adaptive step:

  - ``"c3d8r"`` (default, :class:`~headimpact.solver.elements.C3D8R`, like Abaqus
    C3D8R): one point, Flanagan–Belytschko stiffness hourglass control
    :math:`f_a = k\sum_\alpha \gamma_{a\alpha} q_\alpha`,
    :math:`q_\alpha = \sum_a \gamma_{a\alpha} u_a`,
    :math:`k = \kappa\,\mu\,V\,(B\!:\!B)/8` with γ orthogonal to all linear fields;
    ``C3D8R(hourglass=κ)``, default κ = :data:`DEFAULT_HOURGLASS` = 0.1
    (stabilisation ``"artificial"``).
  - ``"hex8-as"`` (:class:`~headimpact.solver.elements.PhysicalHex`): one point
    with the enhanced-strain bending stiffness of the hourglass modes from the
    material and the geometry, no user κ (stabilisation ``"physical"``).
  - ``"hex8-sri"`` (:class:`~headimpact.solver.elements.SRI`): 2×2×2 Gauss
    points (F-bar), a material state per point, no hourglass modes
    (stabilisation ``"none"``).

  All share the uniform gradient :math:`B_{aI} = V^{-1}\int \partial N_a/\partial
  X_I\,dV` (exact for any trilinear hexahedron; voxel meshes share one B), from
  which the element-mean ``F = I + ∂u/∂X`` of the strain metrics, the bulk
  viscosity and the step is formed, from the displacement, never from positions,
  so rigid motion is exact in float32. The history's ``hourglass`` entry is the
  stabilisation energy of whichever element runs.
- Bulk viscosity (Abaqus): :math:`\sigma_{bv} = \rho L_e\dot\varepsilon_v
  (b_1 c_d + b_2^2 L_e \max(-\dot\varepsilon_v, 0))`, defaults b1 = 0.06, b2 = 1.2,
  with the element's current characteristic length :math:`L_e = \sqrt{3/2}/|F^{-T}B|`
  (h of an undeformed cube, about √3 × the thickness of a thin element, its current one
  when it is sheared or compressed), so its damping ratio is √3 b₁ in every element's
  dilatational mode (``_kernel.bulk_viscous_length``).
- Lumped mass, central differences with a step that may change between steps.
  Critical step of the undeformed model from ``power_iterations`` (default 100)
  Lanczos steps on :math:`M^{-1}K` (K linearised at the reference state, the
  element's own stiffness and stabilisation),
  :math:`\Delta t_{crit} = (2/\omega_{max})(\sqrt{1+b_1^2}-b_1)`. The step is
  adaptive by default: every output interval it is
  :math:`s\,\Delta t_{crit}/\sqrt{r}` with r the growth bound of the current state,
  the smaller of :math:`\max_e r_e` (each element's stiffening ratio,
  ``Element.stiffening``) and :math:`\max_e r_e\,\omega_e^2/\omega_{max}^2` (each
  element's own undeformed frequency, the element eigenvalue inequality; sound with
  the bulk viscosity's current length above, ``Solver.stiffening``) (where r ≥ 10, also of its
  displacement extrapolated to the interval's end, :math:`u + \tau v`, with a
  shorter chunk where r grows fast), and safety s =
  :data:`DEFAULT_SAFETY` = 0.8; ``adaptive=False`` (or a given ``dt``) fixes it
  for the run with s = :data:`FIXED_STEP_SAFETY` = 0.6, room for elements
  compressed to ≈ 0.67 of their size. Each output interval is filled by a whole
  number of equal steps. ``Solver.info()`` reports ``dt``, ``dt_stable``,
  ``dt_critical``, ``omega_max``, ``dt_over_h_c_min``, ``element`` and
  ``stabilisation``.
- Wave-speed cap (``wave_speed_cap``): ``None`` (off), ``"auto"`` (the
  membranes' dilatational speed) or a speed in m/s lowers the bulk modulus of
  the nearly incompressible materials faster than that, for a longer step
  (:func:`headimpact.materials.cap_wave_speed`).
- Loading (default ``frame="skull"``): the equations are solved in the
  skull-fixed frame. Skull nodes are fixed (u = 0) and every free node carries
  the frame forces :math:`-m[a + \alpha\times r + \omega\times(\omega\times r)
  + 2\omega\times v]`, r = X + u − centre, with ω(t), α(t) the skull's angular
  velocity/acceleration **in the head (skull-fixed) frame** — what mouthguard
  sensors measure — and a(t) the linear acceleration of the centre (head
  frame). This is exact for a rigid skull. The Coriolis term uses the mid-step
  velocity (no work). ``frame="inertial"`` instead drives the skull nodes along
  the rigid motion (quaternion integration of ω) with no frame forces; it
  exists for verification. All displacements, velocities and energies are in
  the solve frame (kinetic energy is relative to the skull by default).
- Materials: any :class:`headimpact.materials.Material`; elements are grouped
  by material (contiguous slices internally) and each group's ``stress()`` is
  evaluated on component arrays over its elements (the point function's jaxpr
  re-evaluated elementwise, ``_scalarize``; ``vmap`` as fallback). ``Rigid``
  (skull) elements are not evaluated.
- Performance layout (CPU and GPU, one code path): node fields (3, n_nodes);
  element tensors (3, 3, n_el); corner arrays corner-major (8, 3, n_el) from one
  flat gather, so uniform (voxel) meshes contract gradients, hourglass modes and
  corner forces with plain matrix products and no transposing copies; nodal sums
  by a node-centric gather over the ≤ K incident corners. No XLA flag is set by
  the solver: ``--xla_cpu_prefer_vector_width=512`` gave no measurable gain for
  this step (benchmarks/NOTES.md); users may set ``XLA_FLAGS`` themselves.

Public API
----------
``Solver(mesh, materials, kinematics=None, *, dtype=None, frame="skull",
center=None, element="c3d8r", bulk_viscosity=(0.06, 1.2), safety=None, dt=None,
adaptive=True, wave_speed_cap=None, output_interval=5e-4, fixed_dofs=None,
prescribed=None, power_iterations=100)``

- ``mesh``: :class:`headimpact.geometry.HexMesh`; ``materials``: mapping region
  name (or id) → Material (e.g. ``head_variant("mullins")``); missing ``skull``
  means rigid. ``kinematics``: object with ``angular_velocity(t)`` and
  optionally ``linear_acceleration(t)`` (jnp-traceable in scalar t, (3,) in the
  head frame), or None. The Euler
  force uses the impulse [ω(t + dt/2) − ω(t − dt/2)]/dt of each step (exact
  across the jumps of α of a half-sine pulse); α itself is not sampled.
- ``dtype``: "float32"/"float64" (default: :func:`headimpact.precision.get_dtype`).
- ``center``: rotation centre, m (default origin = head centre of mass).
- ``fixed_dofs`` (n_nodes, 3) bool; ``prescribed=(mask (n_nodes, 3) bool,
  g(t) -> (n_nodes, 3) displacement)`` drives dofs (tests, experiments).

Methods (``state`` is a :class:`SolverState`, an immutable NamedTuple pytree):

- ``init(u0=None, v0=None) -> SolverState``: t = 0, at rest unless given.
- ``step(state, dt=None) -> SolverState``: one step (default :attr:`dt`).
- ``advance(state, t_end, progress=None, on_output=None) -> (SolverState,
  history)``: runs ``lax.fori_loop`` chunks of one output interval each (no
  per-step host sync; the loop and the history are ``_loop.py``);
  after every chunk the output record is appended, checked (NaN/Inf, runaway
  energy) and ``progress(info)`` is called with ``t``, ``t_end`` (s), ``step``,
  ``steps_per_s``, ``eta_s``; ``progress=True`` shows a rich bar. ``history``
  is a dict of numpy arrays, one entry per output time: ``time``, ``mps95``,
  ``mpsr95`` (95th percentiles over brain-bulk elements of the current MPS
  = ½ ln λmax(FFᵀ) and MPSR = λmax(sym Ḟ F⁻¹), 1/s), ``eta_min``,
  ``eta_mean`` (Mullins softening over damaged groups, 1 without damage), and
  energies in J: ``kinetic``, ``internal`` (stored elastic), ``hourglass``
  (the element's stabilisation), ``bulk_viscous`` (dissipated),
  ``damage_dissipated``, ``viscous_dissipated``, ``external_work`` (frame
  forces on the brain in the skull frame / skull reactions in the inertial
  frame), ``internal_work``. Balance:
  kinetic + internal + hourglass + bulk_viscous + damage + viscous ≈
  external_work + initial energy. On divergence it raises
  :class:`~headimpact.errors.InstabilityError` with attributes ``time``,
  ``element`` (original index; in a state NaN over a region, its first element),
  ``region``, ``stiffest`` ((element, region) that set the step at the last good
  output), ``state`` (last good state, at the start of the failed chunk) and
  ``history`` (everything up to it).
- ``cycle_fields(state) -> dict`` of numpy arrays per element in the mesh's
  original order (NaN for rigid elements): ``cmps``, ``cmpsr`` (running maxima
  since the last reset), ``mps`` (current), ``eta``, ``wdev_max`` (J/m³).
- ``reset_cycle(state) -> SolverState``: start a new cycle window.
- ``settle(state) -> SolverState``: the brain at rest in the skull (u = 0,
  v(t) = 0) with its material memory kept (``Material.at_rest`` where a model
  has one: Mullins W_max kept, Prony branches relaxed); skull frame only.
- ``recover(state, interval_s, complete=False) -> SolverState``: after
  ``settle``, each material's ``recover(state, interval_s)`` (the Mullins memory
  fades over a real rest that is not simulated, impact-log studies);
  ``complete=True`` resets every material to its intact initial state.
- ``element_volumes() -> (n_elements,)`` reference volumes in m³, original
  order (rigid: 0).
- ``state_to_dict(state)`` / ``state_from_dict(dict)``: checkpoint as a flat
  dict of numpy arrays (``np.savez``-able); resuming is bit-for-bit.
- ``internal_force(state) -> (n_nodes, 3)`` N; ``time(state)`` s; ``info()``;
  ``stiffening(state, ahead=0)``, ``step_size(stiffening)``, ``worst_element(state)``,
  ``stiffest_element(state)``;
  ``adopt(state)`` (a state of another solver of the same model); attributes ``element``, ``dt``,
  ``dt_stable``, ``dt_critical``, ``steps_per_output``, ``n_elements``.

Typical cycle loop (study layer)::

    solver = Solver(mesh, head_variant("mullins"), sequence, dtype="float32")
    state = solver.init()
    for t0, t1 in sequence.windows:
        state, hist = solver.advance(state, t1, progress=True)
        fields = solver.cycle_fields(state)      # CMPS, CMPSR, η of this cycle
        np.savez(path, **solver.state_to_dict(state))
        state = solver.reset_cycle(state)
"""

from headimpact.solver._solver import Solver
from headimpact.solver._state import SolverState, state_from_dict, state_to_dict
from headimpact.solver._timestep import DEFAULT_SAFETY, FIXED_STEP_SAFETY
from headimpact.solver.elements import (
    DEFAULT_ELEMENT,
    DEFAULT_HOURGLASS,
    ELEMENTS,
    Element,
    make_element,
)

__all__ = [
    "Solver",
    "SolverState",
    "state_to_dict",
    "state_from_dict",
    "Element",
    "ELEMENTS",
    "DEFAULT_ELEMENT",
    "make_element",
    "DEFAULT_HOURGLASS",
    "DEFAULT_SAFETY",
    "FIXED_STEP_SAFETY",
]
