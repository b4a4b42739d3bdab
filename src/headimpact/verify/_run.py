"""Run a verification body's voxel model through the solver and compare it with its exact answer.

FE MPS per element is the current ½ ln λ_max(FFᵀ) of every element at each
sample time (``Solver.cycle_fields(state)["mps"]``, computed from the
solver's F; equal to :func:`headimpact.metrics.max_principal_strain` of
``Solver.deformation_gradient`` to rounding, tested, and computed on the device
without F's copy to the host). For the small strains here it equals the small-strain MPS of the
exact solutions to O(γ²). MPS95 is its volume-weighted 95th percentile
(:func:`headimpact.metrics.weighted_percentile`) over the body's brain
elements: all of them for the sphere, those of the middle third of the slab's
length for the slab (its free ends are not part of the exact problem).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np

from headimpact.errors import ParameterError
from headimpact.geometry import REGION_ID, HexMesh, resolve_layer
from headimpact.materials import cap_layer, load_preset
from headimpact.metrics import weighted_percentile
from headimpact.verify._bodies import (
    BRAIN_REGION,
    HalfSineTranslation,
    middle_third,
    radial_layer,
    shear_slab_mesh,
    torsion_sphere_mesh,
)
from headimpact.verify._slab import ExactResponse, shear_slab_exact
from headimpact.verify._spectral import layer_from_material
from headimpact.verify._sphere import torsion_sphere_exact

__all__ = ["BODIES", "Body", "Comparison", "FEResult", "make_body", "run_fe", "compare", "verify"]

#: Body name → JSON file written by ``headimpact verify``.
BODIES = {"shear-slab": "shear_slab.json", "torsion-sphere": "torsion_sphere.json"}

#: How a resolved CSF layer is built (``make_body``'s ``csf_layer``).
LAYERS = ("extruded", "radial", "faired")


@dataclass(frozen=True, eq=False)
class Body:
    """A verification body: mesh, materials, kinematics, FE sample set and its exact answer.

    Attributes
    ----------
    name : str
        ``"shear-slab"`` or ``"torsion-sphere"``.
    mesh : HexMesh
    materials : dict
        Region name → Material.
    kinematics : object
        Solver kinematics (skull frame).
    sample : ndarray (n_elements,) bool
        Elements whose MPS enters MPS95.
    parameters : dict
        The body's physical parameters (SI; names end in the unit).
    exact : callable
        ``exact(t_end) -> ExactResponse``.
    """

    name: str
    mesh: HexMesh
    materials: dict
    kinematics: object
    sample: np.ndarray
    parameters: dict
    exact: Callable[[float], ExactResponse] = field(repr=False)


def _materials(csf_bulk: float | None):
    brain, csf = load_preset("brain-he"), load_preset("csf")
    if csf_bulk is not None:  # Viscoelastic(base=NeoHooke(mu, bulk, density), g, tau)
        csf = replace(csf, base=replace(csf.base, bulk=float(csf_bulk)))
    return brain, csf


def _resolved(mesh: HexMesh, rows: int, thickness: float, anatomical: bool = False,
              fair: bool = False) -> HexMesh:  # fmt: skip
    """``mesh`` with its CSF replaced by ``rows`` extruded rows of ``thickness`` (0: as it is)."""
    if not rows:
        return mesh
    csf = mesh.region == REGION_ID["csf"]
    return resolve_layer(mesh, csf, thickness, rows, outer=("skull",), anatomical=anatomical,
                         fair=fair)[0]  # fmt: skip


def _slab(resolution: float, smooth: bool, lb, lc, rows: int = 0, anatomical: bool = False):
    """Parameters, mesh, kinematics, sample and exact answer of the shear slab."""
    if smooth:
        raise ParameterError("smooth", smooth, "False for the shear slab (flat layers)")
    p = {
        "brain_half_thickness_m": 0.03,
        "csf_thickness_m": 0.006,
        "peak_velocity_m_s": 0.1,
        "pulse_s": 0.015,
    }
    mesh = shear_slab_mesh(resolution, p["brain_half_thickness_m"], p["csf_thickness_m"])
    mesh = _resolved(mesh, rows, p["csf_thickness_m"], anatomical)
    kin = HalfSineTranslation(p["peak_velocity_m_s"], p["pulse_s"])

    def exact(t_end):
        return shear_slab_exact(
            t_end,
            brain=lb,
            csf=lc,
            brain_half_thickness=p["brain_half_thickness_m"],
            csf_thickness=p["csf_thickness_m"],
            peak_velocity=p["peak_velocity_m_s"],
            pulse=p["pulse_s"],
        )

    return p, mesh, kin, middle_third(mesh), exact


def _sphere(resolution: float, smooth: bool, lb, lc, rows: int = 0, anatomical: bool = False,
            radial: bool = False, fair: bool = False):  # fmt: skip
    """Parameters, mesh, kinematics, sample and exact answer of the torsion sphere."""
    from headimpact.loading import single_axis

    p = {"brain_radius_m": 0.07, "csf_thickness_m": 0.01, "peak_rad_s": 15.0, "pulse_s": 0.015}
    mesh = torsion_sphere_mesh(resolution, p["brain_radius_m"], p["csf_thickness_m"], smooth=smooth)
    if radial:
        mesh = radial_layer(mesh, p["brain_radius_m"], p["csf_thickness_m"], rows)
    else:
        mesh = _resolved(mesh, rows, p["csf_thickness_m"], anatomical, fair)
    kin = single_axis("z", n_cycles=1, peak=p["peak_rad_s"], duration=p["pulse_s"])

    def exact(t_end):
        return torsion_sphere_exact(
            t_end,
            brain=lb,
            csf=lc,
            brain_radius=p["brain_radius_m"],
            csf_thickness=p["csf_thickness_m"],
            peak_rad_s=p["peak_rad_s"],
            pulse=p["pulse_s"],
        )

    return p, mesh, kin, mesh.region == REGION_ID[BRAIN_REGION], exact


def make_body(
    name: str,
    resolution: float,
    *,
    smooth: bool = False,
    csf_bulk: float | None = None,
    csf_rows: int = 0,
    csf_anatomical: bool = False,
    csf_layer: str = "extruded",
) -> Body:
    """Build a verification body at voxel size ``resolution`` (m).

    Parameters
    ----------
    name : {"shear-slab", "torsion-sphere"}
    resolution : float
        Element edge in m.
    smooth : bool
        Sphere only: interface nodes on the smooth spheres.
    csf_bulk : float, optional
        Replace the CSF bulk modulus (Pa), a diagnostic of the staircase's
        volumetric coupling; the exact answers do not depend on it.
    csf_rows : int
        0 (default): the CSF as voxels (⌈thickness / h⌉ rows on the slab). N > 0:
        the CSF layer resolved across its thickness, N extruded rows from the
        brain's surface (:func:`headimpact.geometry.resolve_layer`), its bulk
        modulus capped so that the rows keep the brain's step
        (:func:`headimpact.materials.cap_layer`) unless ``csf_bulk`` is given.
    csf_anatomical : bool
        With ``csf_rows``: the rows of columns the extrusion shortened run at the full
        layer's compliance (``resolve_layer``'s ``anatomical``; the smoothed sphere's
        10 mm layer is extruded 4.1 mm thin in places at 6 mm voxels).
    csf_layer : {"extruded", "radial", "faired"}
        With ``csf_rows``: how the rows are built. "extruded" (default): as on the head,
        offsets of the brain's surface (:func:`headimpact.geometry.resolve_layer`).
        "radial" (the smoothed sphere only): radial columns from the brain's surface to the
        skull's sphere r = b (:func:`~headimpact.verify._bodies.radial_layer`), the exact
        problem's concentric layer, so the run measures the layer's resolution without the
        extrusion's geometry. "faired" (the sphere, plain or smoothed): the head's other
        layer, ``resolve_layer(..., fair=True)``: the brain's surface faired, the columns
        along its smoothed normals, their tops faired, no formula of the sphere used.
    """
    if name not in BODIES:
        raise ParameterError(
            "body", name, " or ".join(BODIES), "run `headimpact verify --help` for the bodies"
        )
    brain, csf = _materials(csf_bulk)
    lb, lc = layer_from_material(brain), layer_from_material(csf)  # the exact answer: real K
    materials = {BRAIN_REGION: brain, "csf": csf}  # no skull entry: rigid
    build = _slab if name == "shear-slab" else _sphere
    if int(csf_rows) != csf_rows or csf_rows < 0:
        raise ParameterError("csf_rows", csf_rows, "an integer >= 0 (0: the CSF as voxels)")
    if csf_anatomical and not csf_rows:
        raise ParameterError("csf_anatomical", csf_anatomical, "False with csf_rows = 0",
                             "it applies to a resolved layer: give csf_rows > 0")  # fmt: skip
    if csf_layer not in LAYERS:
        raise ParameterError("csf_layer", csf_layer, " or ".join(LAYERS))
    radial = csf_layer == "radial"
    if radial and not (name == "torsion-sphere" and smooth and csf_rows and not csf_anatomical):
        raise ParameterError("csf_layer", csf_layer, "'extruded' here",
                             "the radial layer is the smoothed sphere's: pass the torsion "
                             "sphere with smooth=True (--smooth) and csf_rows=N > 0 "
                             "(--csf-rows N), without csf_anatomical (its rows are never "
                             "shortened)")  # fmt: skip
    if csf_layer == "faired" and not (name == "torsion-sphere" and csf_rows):
        raise ParameterError("csf_layer", csf_layer, "'extruded' here",
                             "the faired layer is built on the torsion sphere with "
                             "csf_rows=N > 0 (--csf-rows N); the slab's flat rows need no "
                             "fairing")  # fmt: skip
    if radial:
        build = partial(_sphere, radial=True)
    elif csf_layer == "faired":
        build = partial(_sphere, fair=True)
    p, mesh, kin, sample, exact = build(resolution, smooth, lb, lc, int(csf_rows),
                                        bool(csf_anatomical))  # fmt: skip
    p["csf_rows"] = int(csf_rows)
    p["csf_anatomical"] = bool(csf_anatomical)
    p["csf_layer"] = csf_layer if csf_rows else "voxels"
    if csf_rows and csf_bulk is None:  # the layer's rows keep the brain's step, as in a study
        row = p["csf_thickness_m"] / csf_rows
        materials = cap_layer(materials, "csf", row, resolution, brain.wave_speed())[0]
        csf = materials["csf"]
    p["brain_shear_modulus_pa"] = brain.shear_modulus
    p["brain_density_kg_m3"] = brain.density
    p["csf_shear_modulus_pa"] = csf.shear_modulus
    p["csf_prony_g"] = list(csf.g)
    p["csf_prony_tau_s"] = list(csf.tau)
    p["csf_bulk_modulus_pa"] = csf.bulk_modulus
    p["csf_density_kg_m3"] = csf.density
    return Body(name, mesh, materials, kin, sample, p, exact)


@dataclass(frozen=True)
class FEResult:
    """FE MPS95 history of a body, the run's facts (elements, step, wall time), final state."""

    time: np.ndarray
    mps95: np.ndarray
    info: dict
    state: object = field(default=None, repr=False)


def _sample_mps95(solver, body: Body, times: np.ndarray, progress):
    """Run from rest through ``times`` (s); the final state and MPS95 at each time."""
    volumes = solver.element_volumes()[body.sample]
    state = solver.init()
    mps95 = np.zeros(len(times))
    for i, t in enumerate(times):
        if i:
            state, _ = solver.advance(state, t)
        mps = solver.cycle_fields(state)["mps"][body.sample].astype(float)
        mps95[i] = weighted_percentile(mps, volumes, 95.0)
        if progress is not None:
            progress(float(t), float(times[-1]))
    return state, mps95


def run_fe(
    body: Body,
    t_end: float = 0.215,
    *,
    sample_interval: float = 1e-3,
    dtype="float32",
    progress: Callable[[float, float], None] | None = None,
    solver=None,
    element: str = "c3d8r",
) -> FEResult:
    """Run ``body`` through :class:`headimpact.solver.Solver` and sample MPS95 every interval.

    Parameters
    ----------
    body : Body
    t_end : float
        End of the run, s.
    sample_interval : float
        Time between MPS95 samples, s (≤ 5 ms).
    dtype : str
        Solver precision.
    progress : callable, optional
        ``progress(t, t_end)`` after each sample.
    solver : Solver, optional
        A solver of ``body`` with ``output_interval = sample_interval`` (built if None).
    element : str
        Element formulation of the solver built here (``headimpact.solver.ELEMENTS``;
        ignored with ``solver``).

    Returns
    -------
    FEResult
        ``time`` (n,), ``mps95`` (n,), ``info`` (elements, nodes, dt, steps, wall
        time, the version and git revision at the start) and the final solver ``state``.
    """
    from headimpact.solver import Solver

    if not 0 < sample_interval <= 5e-3:
        raise ParameterError("sample_interval", sample_interval, "0 < interval <= 5 ms")
    if not t_end >= sample_interval:
        raise ParameterError("t_end", t_end, f">= the sample interval {sample_interval} s")
    from headimpact.geometry._writers import _provenance

    code = _provenance()  # the code that runs, not what HEAD is when the run ends
    start = time.perf_counter()
    if solver is None:
        solver = Solver(
            body.mesh, body.materials, body.kinematics, dtype=dtype,
            output_interval=sample_interval, element=element,
        )  # fmt: skip
    n = int(np.floor(t_end / sample_interval + 1e-9))
    times = np.arange(n + 1) * sample_interval
    state, mps95 = _sample_mps95(solver, body, times, progress)
    info = {
        "elements": int(body.mesh.n_elements),
        "deformable_elements": int(solver.n_elements),
        "sampled_elements": int(body.sample.sum()),
        "nodes": int(body.mesh.n_nodes),
        "element": solver.element.name,
        "dt_s": float(solver.dt),
        "steps": int(state.step),
        "precision": np.dtype(dtype).name,
        "wall_time_s": time.perf_counter() - start,
        **code,
    }
    return FEResult(times, mps95, info, state)


@dataclass(frozen=True)
class Comparison:
    """FE against exact MPS95 on the same times, and the summary numbers."""

    time: np.ndarray
    mps95_fe: np.ndarray
    mps95_exact: np.ndarray
    summary: dict


def compare(fe: FEResult, exact: ExactResponse) -> Comparison:
    """Exact MPS95 at the FE sample times and the summary of the difference.

    Summary: peak MPS95 and its time for both, MPS95 at the last time for both,
    and the RMS difference over the window ÷ the exact peak.
    """
    ex = np.interp(fe.time, exact.time, exact.mps95)
    diff = fe.mps95 - ex
    peak = float(ex.max())
    summary = {
        "peak_mps95_fe": float(fe.mps95.max()),
        "peak_mps95_exact": peak,
        "time_of_peak_fe_s": float(fe.time[np.argmax(fe.mps95)]),
        "time_of_peak_exact_s": float(fe.time[np.argmax(ex)]),
        "end_time_s": float(fe.time[-1]),
        "mps95_end_fe": float(fe.mps95[-1]),
        "mps95_end_exact": float(ex[-1]),
        "peak_ratio_fe_over_exact": float(fe.mps95.max() / peak),
        "rms_difference_over_exact_peak": float(np.sqrt(np.mean(diff**2)) / peak),
        "exact_fft_tail": exact.tail,
    }
    return Comparison(fe.time, fe.mps95, ex, summary)


def verify(
    name: str,
    resolution: float,
    t_end: float = 0.215,
    *,
    smooth: bool = False,
    csf_bulk: float | None = None,
    csf_rows: int = 0,
    csf_anatomical: bool = False,
    csf_layer: str = "extruded",
    dtype="float32",
    sample_interval: float = 1e-3,
    progress: Callable[[float, float], None] | None = None,
    element: str = "c3d8r",
) -> tuple[Body, FEResult, Comparison]:
    """Build body ``name`` at ``resolution`` (m), run it, and compare with the exact answer."""
    body = make_body(name, resolution, smooth=smooth, csf_bulk=csf_bulk, csf_rows=csf_rows,
                     csf_anatomical=csf_anatomical, csf_layer=csf_layer)  # fmt: skip
    fe = run_fe(body, t_end, sample_interval=sample_interval, dtype=dtype, progress=progress,
                element=element)  # fmt: skip
    return body, fe, compare(fe, body.exact(t_end))
