"""The ``[solver]`` section translated once into solver options (no sentinels past here)."""

from __future__ import annotations

from headimpact.errors import ConfigError
from headimpact.study._data import SolverOptions

__all__ = ["solver_options", "cap_by_budget", "BY_BUDGET"]

#: ``wave_speed_cap_m_s`` sentinel: the cap where the error budget allows it.
BY_BUDGET = -2.0


def cap_by_budget(solver: dict, head: dict) -> tuple[float, dict | None]:
    """``wave_speed_cap_m_s`` with the error-budget sentinel (-2) resolved, and its record.

    The budget (:func:`~headimpact.metrics.cap_budget`) was measured on the built-in head
    with voxel CSF, membranes as meshed and the c3d8r element: any other head or mesh
    option runs uncapped, and the record says why. Other values pass through (record None).
    """
    from headimpact.metrics import cap_budget

    cap = solver["wave_speed_cap_m_s"]
    if cap != BY_BUDGET:
        if cap < 0 and cap != -1:
            raise ConfigError(
                f"invalid solver.wave_speed_cap_m_s = {cap!r}: a speed in m/s, 0 (off), "
                "-1 (auto: the membranes' dilatational speed) or -2 (by the error budget)"
            )
        return cap, None
    res = float(head["resolution_mm"])
    budget = cap_budget(res)
    record = budget.as_dict()
    other = [why for cond, why in (
        (head["source"] != "builtin", "the budget was measured on the built-in head"),
        (int(head.get("csf_layer_rows", 0)) > 0, "it was measured with voxel CSF"),
        (head.get("membrane_stiffness", "as-meshed") != "as-meshed",
         "it was measured with the membranes as meshed"),
        (solver["element"] != "c3d8r", "it was measured with the c3d8r element"),
    ) if cond]  # fmt: skip
    if other:
        record["applies"] = False
        record["text"] = "uncapped: " + "; ".join(other)
    return (-1.0 if record["applies"] else 0.0), record


def solver_options(solver: dict) -> SolverOptions:
    """The :class:`SolverOptions` of a resolved ``[solver]`` section.

    The study file's sentinels mean: ``wave_speed_cap_m_s`` 0 off, -1 the
    membranes' dilatational speed (``"auto"``), -2 by the error budget (resolved
    before, :func:`cap_by_budget`), else m/s; ``hourglass`` < 0 the element's
    default κ, else ``C3D8R(hourglass=κ)``; ``safety`` 0 the solver's default.
    """
    from headimpact.solver.elements import make_element

    cap = solver["wave_speed_cap_m_s"]
    if cap == BY_BUDGET:
        raise ConfigError("solver.wave_speed_cap_m_s = -2 must be resolved by cap_by_budget")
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
