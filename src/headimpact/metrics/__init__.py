"""Injury metrics on arrays (SPEC §5–§6).

Strain and strain-rate measures, volume-weighted statistics (CMPS95, CSDM,
CSRDM, SVF), kinematic criteria (UBrIC, BrIC), risk curves, damage-evolution
and gyral–sulcal statistics, and CORA.

Per-element arrays have elements on the last axis, ``(..., n_elements)``,
with element volumes ``(n_elements,)``; tensors are ``(..., 3, 3)``. Literature
constants live in ``metrics/data/*.toml`` with their sources and confidence.
"""

from headimpact.metrics._cora import CoraResult, cora, cora_parameters, iso_rating
from headimpact.metrics._discretization import (
    CapBudget,
    ErrorBar,
    cap_budget,
    discretization_table,
    error_bars,
)
from headimpact.metrics._kinematic import (
    bric,
    cycle_peaks,
    kinematic_criteria,
    kinematic_peaks,
    ubric,
)
from headimpact.metrics._risk import (
    ProvisionalRiskWarning,
    RiskCurve,
    injury_risk,
    load_risk_curves,
    probability_at_least_one,
)
from headimpact.metrics._stats import (
    ExponentialFit,
    PairedTest,
    fit_exponential,
    gyral_sulcal_table,
    gyral_sulcal_tests,
    paired_ttest,
    regional_cmps95,
    regional_damage_evolution,
)
from headimpact.metrics._strain import (
    COMPONENTS,
    left_cauchy_green,
    log_strain,
    max_principal_strain,
    max_principal_strain_rate,
    principal_log_strains,
    strain_components,
    strain_rate,
)
from headimpact.metrics._volume import (
    SVF_THRESHOLDS,
    by_region,
    cmps95,
    cmpsr95,
    csdm,
    csrdm,
    cycle_maxima,
    strained_volume_fraction,
    volume_fraction_above,
    weighted_percentile,
)

__all__ = [
    "CapBudget",
    "ErrorBar",
    "cap_budget",
    "error_bars",
    "discretization_table",
    # strain and strain rate
    "COMPONENTS",
    "left_cauchy_green",
    "log_strain",
    "principal_log_strains",
    "max_principal_strain",
    "strain_rate",
    "max_principal_strain_rate",
    "strain_components",
    # volume-weighted statistics
    "weighted_percentile",
    "volume_fraction_above",
    "cycle_maxima",
    "cmps95",
    "csdm",
    "cmpsr95",
    "csrdm",
    "strained_volume_fraction",
    "SVF_THRESHOLDS",
    "by_region",
    # kinematic criteria
    "kinematic_criteria",
    "kinematic_peaks",
    "cycle_peaks",
    "ubric",
    "bric",
    # risk
    "RiskCurve",
    "ProvisionalRiskWarning",
    "load_risk_curves",
    "injury_risk",
    "probability_at_least_one",
    # statistics
    "ExponentialFit",
    "fit_exponential",
    "regional_cmps95",
    "regional_damage_evolution",
    "PairedTest",
    "paired_ttest",
    "gyral_sulcal_tests",
    "gyral_sulcal_table",
    # validation
    "CoraResult",
    "cora",
    "cora_parameters",
    "iso_rating",
]
