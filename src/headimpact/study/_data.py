"""The study's data: what planning resolves and what a run records (a leaf module).

Planning (:mod:`headimpact.study.plan`) turns a config into a :class:`StudyPlan`
of :class:`RunSpec` s; every executor (:mod:`headimpact.study.execute`) hands each
spec to :func:`~headimpact.study.execute.run_one`, which returns a
:class:`RunRecord`; finalising (:mod:`headimpact.study.finalise`) analyses the
records. A spec is plain picklable data that holds everything a run needs, already
resolved — materials, solver options, device, precision, checkpoint identity — so a
run reads no config. This module imports nothing else of the study.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "LoadingCase",
    "Variant",
    "SolverOptions",
    "RunSpec",
    "RunRecord",
    "StudyPlan",
    "run_key",
    "MAIN",
    "INTACT",
]

#: Run roles: a study's own runs, and the intact-brain reference runs of an impact log.
MAIN, INTACT = "main", "intact"


@dataclass(frozen=True, eq=False)
class LoadingCase:
    """One run's loading.

    Attributes
    ----------
    name : str
        Case name (axis, ``multiaxial``, ``measured`` or an athlete), file-name safe.
    kinematics : object
        A :class:`~headimpact.loading.Sequence`, ``MeasuredSequence`` or
        ``ImpactSequence`` (cycle windows, peaks, ω(t), α(t), a(t)).
    settle : bool
        Bring the brain to rest in the skull at every cycle end (memory kept).
    recovery_s : tuple of float, optional
        Impact-log cases: after impact k the material recovers for
        ``recovery_s[k]`` s of real time (one entry per impact but the last);
        None: no recovery (the paper's sequences).
    intact : bool
        A reference case: every impact meets an intact brain (memory reset).
    impacts : tuple of dict
        Impact-log metadata per impact (athlete, time, interval, extra columns).
    digest : str
        SHA-256 of the inputs the kinematics were read from ("" when the config
        determines them): a checkpoint is only resumed on the same data.
    """

    name: str
    kinematics: Any
    settle: bool = False
    recovery_s: tuple[float, ...] | None = None
    intact: bool = False
    impacts: tuple[dict, ...] = field(default_factory=tuple)
    digest: str = ""

    @property
    def n_cycles(self) -> int:
        """Number of impacts (cycles)."""
        return int(self.kinematics.n_cycles)


@dataclass(frozen=True, eq=False)
class Variant:
    """A model variant's materials, built once per study.

    Attributes
    ----------
    name : str
        Built-in (``mullins``, ``he``, ``lvhe``) or ``[variants.custom]`` name.
    materials : dict of str -> Material
        Region name -> material.
    memory : bool
        A material keeps a memory of its loading across rests (Mullins W_max).
    recovery : str
        How the brain recovers between impacts, with source and confidence (report).
    """

    name: str
    materials: dict
    memory: bool
    recovery: str


@dataclass(frozen=True)
class SolverOptions:
    """The ``[solver]`` section translated into :class:`~headimpact.solver.Solver` options.

    The study file's sentinels are gone: the element is an element object (κ in
    ``C3D8R(hourglass=κ)``), the wave-speed cap None (off), ``"auto"`` (the
    membranes' c_d) or m/s, the safety None for the solver's default.

    Attributes
    ----------
    element : Element
    precision : str
        ``"float32"`` or ``"float64"``.
    device : str
        ``"cpu"`` or ``"gpu"``.
    output_interval : float
        s.
    adaptive : bool
    wave_speed_cap : None, "auto" or float
    safety : float or None
    maxima_interval : float
        s; 0: the running maxima cover every step, > 0: frames at its multiples.
    """

    element: Any
    precision: str
    device: str
    output_interval: float
    adaptive: bool
    wave_speed_cap: Any
    safety: float | None
    maxima_interval: float = 0.0

    def solver_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~headimpact.solver.Solver` (the base step)."""
        kwargs: dict[str, Any] = {
            "dtype": self.precision,
            "output_interval": self.output_interval,
            "element": self.element,
            "adaptive": self.adaptive,
            "wave_speed_cap": self.wave_speed_cap,
            "maxima_interval": self.maxima_interval,
        }
        if self.safety is not None:
            kwargs["safety"] = self.safety
        return kwargs


def run_key(variant: str, case: str, role: str = MAIN) -> str:
    """File-name stem of a run: ``<variant>_<case>``, ``_<role>`` for a reference run."""
    return f"{variant}_{case}" + ("" if role == MAIN else f"_{role}")


@dataclass(frozen=True, eq=False)
class RunSpec:
    """One (variant, loading case) run of a study, resolved.

    Attributes
    ----------
    variant : str
    materials : dict of str -> Material
        The variant's materials (region name -> material).
    case : LoadingCase
        Kinematics and what happens between impacts.
    solver : SolverOptions
    identity : dict
        What the run's checkpoint must match to be resumed (physics config,
        variant, case, mesh digest, element count, version, input digest, role).
    out : str
        The study's output directory (absolute; shared by every worker).
    head_file, head_sha256 : str
        The cached head (``out/head.npz``) and its mesh digest.
    session : str
        Id of the study session that planned the run (heartbeats, stop requests,
        retries of a run whose worker died).
    threads : str
        ``"all cores"`` (in process), ``"one core"`` (a CPU worker) or ``"gpu"``.
    sample_strains : bool
        Record the validation strain statistics at every output interval.
    role : str
        :data:`MAIN`, or :data:`INTACT`: the reference run of a case's impacts on an
        intact brain (impact-log amplification).
    checkpoint_every_s : float
        Wall time between checkpoints inside a cycle (0: at cycle boundaries only;
        a stopped run checkpoints where it is either way).
    """

    variant: str
    materials: dict
    case: LoadingCase
    solver: SolverOptions
    identity: dict
    out: str
    head_file: str
    head_sha256: str
    session: str
    threads: str = "all cores"
    sample_strains: bool = False
    role: str = MAIN
    checkpoint_every_s: float = 1800.0

    @property
    def key(self) -> str:
        """File-name stem of the run's checkpoint and heartbeat."""
        return run_key(self.variant, self.case.name, self.role)

    @property
    def label(self) -> str:
        """The run's name on a progress bar: ``variant/case`` (``(role)`` for a reference)."""
        return f"{self.variant}/{self.case.name}" + ("" if self.role == MAIN else f" ({self.role})")

    def record(self) -> RunRecord:
        """An empty record of this run."""
        return RunRecord(self.variant, self.case.name, self.case.n_cycles, role=self.role)


@dataclass
class RunRecord:
    """Everything recorded for one (variant, loading case) run.

    Attributes
    ----------
    variant, case : str
        Model variant and loading case names.
    n_cycles : int
        Planned cycles.
    cycles : list of dict
        One row per completed cycle (columns of ``CYCLE_COLUMNS`` that the run
        itself knows; risk and P>=1 columns are filled by the analysis).
    fields : dict of str -> ndarray (n_done, n_elements)
        Per-cycle element fields: ``cmps``, ``cmpsr``, and the material's memory
        ``eta`` (softening η, min over an element's points) or ``wdev_max``
        (W_dev,max, J/m³), in the order of completed cycles; ``eta_rest`` (η at
        rest after each impact) in impact-log runs.
    history : dict of str -> ndarray (n_samples,)
        ``time_s``, ``dt``, ``mps95``, ``mpsr95`` and the energies in J.
    status : str
        ``"complete"``, ``"partial"`` (stopped by an error or interrupt) or
        ``"pending"``.
    error : str
        Why a run stopped, if it did.
    info : dict
        Solver facts: ``element``, ``stabilisation``, ``dt_s``, ``steps``,
        ``build_s`` and ``solve_s`` (s), ``threads``, ``refinements``, ``moduli``.
    role : str
        :data:`MAIN`, or :data:`INTACT` for the reference run of an impact-log
        case's impacts on an intact brain.
    volume : ndarray (n_elements,), optional
        Element volumes as the run's solver computed them, m³ (not written).
    """

    variant: str
    case: str
    n_cycles: int
    cycles: list[dict] = field(default_factory=list)
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    history: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = "pending"
    error: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    role: str = MAIN
    volume: np.ndarray | None = field(default=None, repr=False)

    @property
    def key(self) -> str:
        """File-name stem ``<variant>_<case>`` (``_<role>`` appended for reference runs)."""
        return run_key(self.variant, self.case, self.role)

    @property
    def n_done(self) -> int:
        """Number of completed cycles."""
        return len(self.cycles)


@dataclass
class StudyPlan:
    """A planned study: config, output directory, head, variants, cases and run specs.

    Planning writes nothing; execution claims ``out`` and writes the head file
    and the resolved config before the first run starts.

    Attributes
    ----------
    config : dict
    out : Path
    head : Head
        The head model (saved as ``out/head.npz`` for the workers).
    variants : dict of str -> Variant
    cases : list of LoadingCase
        The main loading cases, in run order.
    specs : list of RunSpec
        Main runs (variant × case), then reference runs (impact-log intact brain).
    provenance : dict
        Version, git revision, device, precision, output directory, resumed.
    head_key : dict
        What the head file is keyed on (``[head]``, densities, version).
    """

    config: dict
    out: Path
    head: Any
    variants: dict[str, Variant]
    cases: list[LoadingCase]
    specs: list[RunSpec]
    provenance: dict = field(default_factory=dict)
    head_key: dict = field(default_factory=dict)

    @property
    def session(self) -> str:
        """The study session's id (heartbeats, stop requests)."""
        return self.specs[0].session if self.specs else ""

    @property
    def head_file(self) -> Path:
        """Where the head is saved for the runs."""
        return Path(self.specs[0].head_file) if self.specs else self.out / "head.npz"

    @property
    def references(self) -> dict[str, LoadingCase]:
        """Run key -> loading case of the reference runs."""
        return {s.key: s.case for s in self.specs if s.role != MAIN}
