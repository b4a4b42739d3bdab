"""The ``[solver]`` section translated once into solver options (no sentinels past here)."""

from __future__ import annotations

from headimpact.errors import ConfigError
from headimpact.study._data import SolverOptions

__all__ = ["solver_options"]


def solver_options(solver: dict) -> SolverOptions:
    """The :class:`SolverOptions` of a resolved ``[solver]`` section.

    The study file's sentinels mean: ``wave_speed_cap_m_s`` 0 off, < 0 the
    membranes' dilatational speed (``"auto"``), else m/s; ``hourglass`` < 0 the
    element's default κ, else ``C3D8R(hourglass=κ)``; ``safety`` 0 the solver's
    default.
    """
    from headimpact.solver.elements import make_element

    cap = solver["wave_speed_cap_m_s"]
    options = {"hourglass": solver["hourglass"]} if solver["hourglass"] >= 0 else {}
    name = solver["element"]
    if options and name != "c3d8r":
        raise ConfigError(
            f"invalid solver.hourglass = {solver['hourglass']!r}: only the c3d8r element has "
            f"an hourglass coefficient κ, and solver.element = {name!r}; remove "
            "solver.hourglass (or set it to -1) or use solver.element = 'c3d8r'"
        )
    return SolverOptions(
        element=make_element(name, **options),
        precision=solver["precision"],
        device=solver["device"],
        output_interval=solver["output_interval_ms"] * 1e-3,
        adaptive=bool(solver["adaptive_step"]),
        wave_speed_cap=None if cap == 0 else ("auto" if cap < 0 else float(cap)),
        safety=float(solver["safety"]) if solver["safety"] > 0 else None,
        maxima_interval=solver["maxima_interval_ms"] * 1e-3,
    )
