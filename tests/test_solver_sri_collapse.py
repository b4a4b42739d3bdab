"""A hex8-sri Gauss point near collapse in a soft viscoelastic (CSF) element (issue 17).

On the sagittal load the brain shears the one-voxel CSF layer into a trilinear
field in which one Gauss point nearly collapses (det F_q = 0.027) while the
element's mean stays J = 1.0005. F-bar hands the material there the point's
distortion at the mean volume, F̄_q = (J̄/J_q)^{1/3} F_q (J̄/J_q = 37). The forces
stay sound, but the Prony branch measures its stored energy in the reference
frame, ψ = Q:Q/(4 μ g) with Q ∝ C̄⁻¹: 1e10 J/m³ at that point, an internal energy
of 1600 J and a viscous dissipation of −4 J for 1.3 J of work, and the runaway
check, which bounded the stored energy alone, stopped the run (43 ms at 10 mm,
17.5 ms at 6 mm, whatever the safety factor). The check now bounds stored plus
dissipated energy, which is the internal work whatever the split. The minimal
case: one CSF element in the pure ξηζ hourglass mode, whose mean gradient is zero
(J̄ = 1 exactly) while four of its Gauss points go to det F_q = 1 − 2a/(3h).
"""

import jax.numpy as jnp
import numpy as np

from headimpact.geometry import REGION_ID, voxels_to_mesh
from headimpact.materials import NeoHooke, Viscoelastic
from headimpact.solver import Solver

H = 0.01  # element edge, m
#: the built-in CSF with the auto wave-speed cap's bulk modulus (the failing run's)
CSF = Viscoelastic(NeoHooke(mu=500.0, bulk=1.1e8, density=1040.0), (0.8,), (1.25e-3,))
J_MIN = 0.03  # smallest Gauss-point Jacobian reached
T = 4e-3  # the pulse: the hourglass amplitude rises and falls as sin(π t / T)


def collapse_solver(dtype):
    mesh = voxels_to_mesh(np.full((1, 1, 1), REGION_ID["csf"], np.int32), np.diag([H, H, H, 1.0]))
    xi = np.sign(mesh.nodes - mesh.nodes.mean(axis=0))  # corner signs ±1
    a = 1.5 * H * (1.0 - J_MIN)  # det F_q = 1 ± 2a/(3h) at the points
    pattern = np.zeros((mesh.n_nodes, 3))
    pattern[:, 0] = a * xi[:, 0] * xi[:, 1] * xi[:, 2]  # u_x = a ξηζ
    pattern = jnp.asarray(pattern, dtype)
    driven = np.zeros((mesh.n_nodes, 3), bool)
    driven[:, 0] = True  # y and z free (the stable-step estimate needs free dofs)
    return Solver(mesh, {"csf": CSF}, dtype=dtype, element="hex8-sri", output_interval=T / 40,
                  prescribed=(driven, lambda t: jnp.sin(jnp.pi * t / T) * pattern))  # fmt: skip


def test_a_collapsing_gauss_point_of_a_viscoelastic_element_is_not_a_runaway():
    """Float32 (production): the run completes (it raised a runaway at 1.5 ms), the mean
    stays J = 1 while the points collapse, and stored + dissipated energy is the work done."""
    solver = collapse_solver("float32")
    mid, _ = solver.advance(solver.init(), T / 2)
    np.testing.assert_allclose(np.linalg.det(solver.deformation_gradient(mid)), 1.0, atol=1e-3)
    state, hist = solver.advance(mid, T)
    work = hist["internal_work"]
    assert np.all(np.isfinite(hist["internal"])) and np.max(work) > 0
    held = hist["internal"] + hist["viscous_dissipated"]
    np.testing.assert_allclose(held, work, atol=2e-2 * np.max(np.abs(held)))
    # the split itself is off at the collapse (what stopped the run before)
    assert np.max(hist["internal"]) > 10 * np.max(work)
