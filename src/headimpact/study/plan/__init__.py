"""Plan a study: config → head, variants, loading cases and one resolved run spec per run."""

from headimpact.study._head import mesh_kind
from headimpact.study.plan._inputs import measured_options
from headimpact.study.plan._plan import git_revision, physics_config, plan_study
from headimpact.study.plan._solver import BY_BUDGET, cap_by_budget, solver_options
from headimpact.study.plan._variants import head_densities, materials_for, study_variants

__all__ = [
    "plan_study",
    "measured_options",
    "solver_options",
    "cap_by_budget",
    "BY_BUDGET",
    "physics_config",
    "git_revision",
    "study_variants",
    "head_densities",
    "materials_for",
    "mesh_kind",
]
