"""From recorded runs to the study's tables: calls :mod:`headimpact.metrics` only.

Cycle-wise metrics use only that cycle's window (SPEC §5): the solver's
per-element running maxima since the cycle reset (CMPS, CMPSR) and the MPS95
history samples inside the window; history enters only through the material
state.
"""

from __future__ import annotations

import warnings

import numpy as np

from headimpact.errors import InstabilityError
from headimpact.regions import BRAIN_BULK, REGION_ID

__all__ = ["analyse"]

#: Hourglass energy above this fraction of internal energy is flagged (SPEC §7).
HOURGLASS_LIMIT = 0.05
#: MPS95 left at the end of a rest, as a fraction of the cycle peak (SPEC §4: < 10 %).
RESIDUAL_LIMIT = 0.10


def analyse(results, plan) -> None:
    """Fill ``results.cycles``, regions, gyral–sulcal tables, strain rate and warnings.

    ``plan`` (:class:`~headimpact.study._data.StudyPlan`) gives the loading cases,
    the variants, the reference runs' cases and the element the runs used.
    """
    from headimpact import metrics as mt

    cases = plan.cases
    config = results.config
    risk = config["risk"]
    curves = mt.load_risk_curves(risk["override"] or None)
    chosen = {
        "cmps95": curves[risk["cmps95_curve"]],
        "csdm15": curves[risk["csdm15_curve"]],
        "ubric": curves[risk["ubric_curve"]],
    }
    results.risk_curves = [
        {
            "name": c.name,
            "predictor": key,
            "formula": f"Weibull scale {c.scale:.4g}, shape "
            f"{c.shape:.4g}"
            + (
                f", x' = {c.map_slope:g} x + {c.map_intercept:g}"
                if (c.map_slope, c.map_intercept) != (1.0, 0.0)
                else ""
            ),
            "source": c.source,
            "confidence": c.confidence,
            "provisional": c.provisional,
        }
        for key, c in chosen.items()
    ]
    region = np.asarray(results.mesh["region"])
    brain = np.isin(region, [REGION_ID[n] for n in BRAIN_BULK])
    volume = np.asarray(results.mesh["volume"], float)
    seqs = {c.name: c.kinematics for c in cases}
    kin = {name: mt.cycle_peaks(seq) for name, seq in seqs.items()}
    results.cycles = []
    for run in results.runs:
        seq = seqs[run.case]
        rows = _cycle_rows(run, seq, kin[run.case], brain, volume, risk, chosen, mt)
        run.cycles = rows
        results.cycles.extend(rows)
    results.regions = _regions(results, brain, region, volume, mt)
    results.gyral_sulcal, results.gyral_sulcal_stats = _gyral_sulcal(results, mt)
    results.strain_rate = _strain_rate(results)
    results.validation = _validation(results)
    if config["loading"]["type"] == "impact-log":
        from headimpact.study.finalise._population import population

        population(results, plan, brain, volume, chosen, mt)
    stabilisation = plan.specs[0].solver.element.stabilisation if plan.specs else "none"
    results.warnings = _warnings(results, chosen, stabilisation)


def _validation(results) -> dict:
    """Strain histories of a measured-kinematics study and, with data, the CORA table."""
    if results.config["loading"]["type"] != "measured":
        return {}
    hist = {}
    for run in results.runs:
        h = run.history
        if h and "mps50" in h:
            hist[run.variant] = {
                "time_s": h["time_s"],
                "mps95": h["mps95_field"],
                "mps50": h["mps50"],
                **{k: v for k, v in h.items() if k.startswith(("svf_", "e"))},
            }
    out = {"histories": hist}
    path = results.config["validation"]["experimental"]
    if path:
        from headimpact.study.finalise._cora import cora_table

        out["cora"] = cora_table(results, path)
    return out


def _cycle_rows(run, seq, peaks, brain, volume, risk, chosen, mt) -> list[dict]:
    n = run.n_done
    if n == 0:
        return []
    w_peak, a_peak = (np.asarray(p)[:n] for p in peaks)
    ubric = np.asarray(mt.ubric(w_peak, a_peak, critical=risk["ubric_preset"]))
    bric = np.asarray(mt.bric(w_peak))
    cmps = run.fields["cmps"][:n][:, brain]
    cmpsr = run.fields["cmpsr"][:n][:, brain]
    bad = ~(np.isfinite(cmps) & np.isfinite(cmpsr))
    if bad.any():
        k, e = np.argwhere(bad)[0]
        raise InstabilityError(
            f"run {run.variant}/{run.case}: the solver returned non-finite cycle maxima for "
            f"{int(bad.any(axis=0).sum())} brain elements (first: cycle {k + 1}, brain element "
            f"{int(np.flatnonzero(brain)[e])}); the checkpoints are kept in checkpoints/"
        )
    vol = volume[brain]
    values = {
        "cmps95": np.asarray(mt.cmps95(cmps, vol)),
        "csdm15": np.asarray(mt.csdm(cmps, vol, 0.15)),
        "cmpsr95": np.asarray(mt.cmpsr95(cmpsr, vol)),
        "csrdm40": np.asarray(mt.csrdm(cmpsr, vol, 40.0)),
        "csrdm50": np.asarray(mt.csrdm(cmpsr, vol, 50.0)),
    }
    h = run.history
    windows = seq.windows[:n]
    mps95_peak = np.full(n, np.nan)
    if h and len(h["time_s"]):
        t = np.asarray(h["time_s"])
        for k, (a, b) in enumerate(windows):
            inside = (t > a) & (t <= b)
            if inside.any():
                mps95_peak[k] = float(np.max(h["mps95"][inside]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # provisional curves are flagged in the report
        p = {
            "cmps95": np.asarray(chosen["cmps95"](values["cmps95"])),
            "csdm15": np.asarray(chosen["csdm15"](values["csdm15"])),
            "ubric": np.asarray(chosen["ubric"](ubric)),
        }
    p1 = {k: np.asarray(mt.probability_at_least_one(p[k])) for k in ("cmps95", "csdm15")}
    rows = []
    for k in range(n):
        rows.append({
            "variant": run.variant, "case": run.case, "cycle": k + 1,
            "t_start_s": float(windows[k, 0]), "t_end_s": float(windows[k, 1]),
            "peak_wx": float(w_peak[k, 0]), "peak_wy": float(w_peak[k, 1]),
            "peak_wz": float(w_peak[k, 2]), "peak_ax": float(a_peak[k, 0]),
            "peak_ay": float(a_peak[k, 1]), "peak_az": float(a_peak[k, 2]),
            "ubric": float(ubric[k]), "bric": float(bric[k]),
            "mps95_peak": float(mps95_peak[k]),
            **{key: float(v[k]) for key, v in values.items()},
            "p_cmps95": float(p["cmps95"][k]), "p_csdm15": float(p["csdm15"][k]),
            "p_ubric": float(p["ubric"][k]),
            "p_atleast1_cmps95": float(p1["cmps95"][k]),
            "p_atleast1_csdm15": float(p1["csdm15"][k]),
        })  # fmt: skip
    return rows


def _regions(results, brain, region, volume, mt) -> list[dict]:
    """Per-region CMPS95 per cycle, and the exponential fit where ≥ 3 cycles exist."""
    rows = []
    region, volume = region[brain], volume[brain]
    for run in results.runs:
        if run.n_done == 0:
            continue
        cmps = run.fields["cmps"][: run.n_done][:, brain]
        per_region = mt.regional_cmps95(cmps, volume, region)
        for name, values in per_region.items():
            for k, v in enumerate(np.atleast_1d(values)):
                rows.append(
                    {
                        "variant": run.variant,
                        "case": run.case,
                        "region": name,
                        "cycle": k + 1,
                        "cmps95": float(v),
                    }
                )
        if run.n_done >= 3:
            for fit in mt.regional_damage_evolution(cmps, volume, region):
                rows.append(
                    {
                        "variant": run.variant,
                        "case": run.case,
                        "region": fit["region"],
                        "cycle": 0,
                        "cmps95": "",
                        "k": fit["k"],
                        "k_se": fit["k_se"],
                        "A": fit["A"],
                        "b": fit["b"],
                        "d": 1.0,
                        "fit_ok": bool(fit["converged"]),
                    }
                )
    return rows


def _gyral_sulcal(results, mt) -> tuple[list[dict], list[dict]]:
    """Per-pair CMPS per cycle (per case and averaged over cases) and paired t-tests."""
    pairs = np.asarray(results.mesh.get("pairs", np.zeros((0, 2))), int)
    if len(pairs) < 2:
        return [], []
    rows, stats = [], []
    for variant in results.variants:
        runs = [r for r in results.runs if r.variant == variant and r.n_done >= 2]
        if not runs:
            continue
        n = min(r.n_done for r in runs)
        g = np.stack([r.fields["cmps"][:n][:, pairs[:, 0]].T for r in runs])  # (dir, pair, cyc)
        s = np.stack([r.fields["cmps"][:n][:, pairs[:, 1]].T for r in runs])
        blocks = [(r.case, g[i], s[i]) for i, r in enumerate(runs)]
        if len(runs) > 1:
            blocks.append(("mean", g.mean(axis=0), s.mean(axis=0)))
        for case, gc, sc in blocks:
            for p in range(len(pairs)):
                for k in range(n):
                    rows.append({
                        "variant": variant, "case": case, "pair": p,
                        "gyral_element": int(pairs[p, 0]), "sulcal_element": int(pairs[p, 1]),
                        "cycle": k + 1, "cmps_gyral": float(gc[p, k]),
                        "cmps_sulcal": float(sc[p, k]),
                        "ratio_gyral": float(gc[p, k] / gc[p, 0]) if gc[p, 0] > 0 else np.nan,
                        "ratio_sulcal": float(sc[p, k] / sc[p, 0]) if sc[p, 0] > 0 else np.nan,
                    })  # fmt: skip
        tests = [(r.case, g[i : i + 1], s[i : i + 1]) for i, r in enumerate(runs)]
        if len(runs) > 1:  # each quantity per direction, then averaged over directions
            tests.append(("mean", g, s))
        for case, gt, st in tests:
            if np.any(gt[..., 0] <= 0) or np.any(st[..., 0] <= 0):
                continue
            for row in mt.gyral_sulcal_tests(gt, st):
                stats.append(
                    {
                        "variant": variant,
                        "case": case,
                        "quantity": {"absolute": "cmps"}.get(row["quantity"], row["quantity"]),
                        "cycle": row["cycle"],
                        "n": row["n"],
                        "mean_gyral": row["mean_gyral"],
                        "mean_sulcal": row["mean_sulcal"],
                        "t": row["t"],
                        "p": row["p"],
                        "effect_size": row["cohen_dz"],
                    }
                )
    return rows, stats


def _strain_rate(results) -> list[dict]:
    rows = []
    for run in results.runs:
        if not run.cycles:
            continue
        a, b = run.cycles[0], run.cycles[-1]
        rows.append(
            {
                "variant": run.variant,
                "case": run.case,
                "last_cycle": b["cycle"],
                **{f"{k}_first": a[k] for k in ("cmpsr95", "csrdm40", "csrdm50")},
                **{f"{k}_last": b[k] for k in ("cmpsr95", "csrdm40", "csrdm50")},
            }
        )
    return rows


def _warnings(results, chosen, stabilisation: str) -> list[str]:
    """The report's warnings: risk coefficients, numerics, loading and run outcomes."""
    return (
        _risk_warnings(chosen)
        + _hourglass_warning(results, stabilisation)
        + _step_warning(results)
        + _loading_warnings(results)
        + _run_warnings(results)
    )


def _risk_warnings(chosen) -> list[str]:
    out = []
    for key, curve in chosen.items():
        if curve.provisional:
            out.append(
                f"Risk curve {curve.name!r} (p_{key}) uses PROVISIONAL coefficients "
                f"({curve.confidence}). Override them with [risk.override.{curve.name}]."
            )
        elif "UNCONFIRMED" in curve.confidence:
            out.append(f"Risk curve {curve.name!r} (p_{key}): {curve.confidence}.")
    return out


def _stabilisation_ratios(run) -> tuple[float, float] | None:
    """(largest, at the internal-energy peak) stabilisation/internal energy ratio of a run.

    The internal energy is what the materials took of the work: stored plus dissipated
    (viscous and damage), as Abaqus's ALLIE counts it. The stored energy alone is not a
    safe divisor: a Prony CSF point sheared far beyond small strain stores more branch
    energy than the work done and "dissipates" the difference negatively (their sum is
    the work), which hid a resolved 4 mm head's hourglass energy behind 1.8e4 J of it
    (``benchmarks/NOTES.md``, "The stored/dissipated split of the CSF").
    """
    h = run.history
    if not (h and "hourglass" in h and "internal" in h and len(h["internal"])):
        return None
    internal, stab = np.asarray(h["internal"], float), np.asarray(h["hourglass"])
    for spent in ("viscous_dissipated", "damage_dissipated"):
        if spent in h:
            internal = internal + np.asarray(h[spent], float)
    ok = internal > 1e-3 * internal.max() if internal.max() > 0 else internal > 0
    if not ok.any():
        return None
    return float(np.max(stab[ok] / internal[ok])), float(stab[np.argmax(internal)] / internal.max())


def _hourglass_warning(results, stabilisation: str) -> list[str]:
    """The hourglass-energy guideline (SPEC §7), for an element whose stabilisation is artificial.

    ``stabilisation`` is the element's kind: ``"artificial"`` (C3D8R's hourglass
    control: its energy is a numerical artefact, held to the 5 % guideline),
    ``"physical"`` (hex8-as: the bending energy the one-point rule misses, part of
    the tissue's strain energy) or ``"none"``.
    """
    ratios = []
    for run in results.runs:
        r = _stabilisation_ratios(run)
        if r is not None:
            ratios.append((*r, run.key))
            name = "hourglass" if stabilisation == "artificial" else "stabilisation"
            run.info[f"{name}_ratio_max"], run.info[f"{name}_ratio_at_peak_internal"] = r
    if not ratios or stabilisation != "artificial":
        return []
    worst, at_peak, key = max(ratios)
    level = "exceeds" if worst > HOURGLASS_LIMIT else "stays below"
    advice = "; treat strains with caution and refine the mesh." if worst > HOURGLASS_LIMIT else "."
    return [
        f"Hourglass energy: the largest ratio of hourglass to internal energy (stored + "
        f"dissipated by the materials) is "
        f"{100 * worst:.2f} % ({key}; {100 * at_peak:.2f} % at the peak of internal "
        f"energy), which {level} the {100 * HOURGLASS_LIMIT:g} % guideline" + advice
    ]


def maxima_sampling(config: dict) -> str:
    """How the run's per-element maxima (CMPS, CMPSR, CSDM, CSRDM) were sampled, in words."""
    frame = float(config.get("solver", {}).get("maxima_interval_ms", 0.0))
    if frame == 0:
        return "per-element cycle maxima are tracked at every step"
    return (
        f"per-element cycle maxima (CMPS, CMPSR, CSDM, CSRDM) are taken from frames every "
        f"{frame:g} ms (solver.maxima_interval_ms), not every step: compare them only with "
        "results sampled the same way"
    )


def _step_warning(results) -> list[str]:
    """The explicit time step: the range the adaptive step took, or the fixed step."""
    prov = results.provenance
    tail = "; " + maxima_sampling(results.config) + "."
    if prov.get("adaptive_step") and prov.get("dt_range_s"):
        lo, hi = prov["dt_range_s"]
        return [
            f"Adaptive explicit time step {lo * 1e6:.3g}–{hi * 1e6:.3g} µs (the stable step of "
            "the deformed mesh times the safety factor, recomputed every output interval)" + tail
        ]
    dts = sorted({r.info["dt_s"] for r in results.runs if "dt_s" in r.info})
    if not dts:
        return []
    return [
        "Explicit time step "
        + ", ".join(f"{d * 1e6:.3g} µs" for d in dts)
        + " (stable-step estimate from the assembled system times the safety factor)"
        + tail
    ]


def residual_strain(run) -> float | None:
    """Largest MPS95 at the end of a cycle window over the window's peak MPS95.

    The paper chose its 200 ms rest so that brain strain falls below 10 % of its
    peak before the next impact; this measures whether it did here (None when
    the run has no MPS95 history).
    """
    h = run.history
    if not h or "mps95" not in h or not len(h["mps95"]):
        return None
    t, mps = np.asarray(h["time_s"]), np.asarray(h["mps95"])
    worst = None
    for row in run.cycles:
        inside = (t > row["t_start_s"]) & (t <= row["t_end_s"] + 1e-12)
        if inside.sum() < 2 or mps[inside].max() <= 0:
            continue
        ratio = float(mps[inside][-1] / mps[inside].max())
        worst = ratio if worst is None else max(worst, ratio)
    return worst


#: A record that ends above this fraction of its peak |ω| is noted in the report.
END_OMEGA_NOTE = 0.10


def _record_warnings(results) -> list[str]:
    """Measured records: the window simulated, and records that ended still rotating."""
    out = []
    load = results.config["loading"]
    for case, rec in results.provenance.get("records", {}).items():
        spans = "; ".join(
            f"impact {w['impact']}: {1e3 * w['start_s']:.4g}–{1e3 * w['end_s']:.4g} ms"
            for w in rec["windows"]
        )
        out.append(f"Measured records ({case}), window mode {rec['windows'][0]['mode']!r} "
                   f"(loading.window): the part of each record simulated — {spans}.")  # fmt: skip
        for e in rec["end_taper"]:
            end, peak = e["end_omega_rad_s"], e["peak_omega_rad_s"]
            if end > END_OMEGA_NOTE * peak:
                out.append(
                    f"{e['file']}, impact {e['impact']}: the record ends at |ω| = {end:.3g} "
                    f"rad/s ({100 * end / peak:.0f} % of its peak {peak:.3g} rad/s); the head "
                    f"was brought to rest smoothly over {1e3 * e['taper_s']:.3g} ms "
                    f"(loading.end_taper_ms = {load['end_taper_ms']:g}), an assumption, not a "
                    "measurement."
                )
    return out


def _loading_warnings(results) -> list[str]:
    out = _record_warnings(results)
    load = results.config["loading"]
    if load.get("rest_mode") == "settled":
        out.append(
            "Rest mode 'settled': at the end of every rest the brain was brought to rest "
            "in the skull (displacement and velocity set to zero, material memory kept), "
            "so cycle-to-cycle changes come from the material state alone."
        )
    elif load["type"] != "measured":
        if load["rest_ms"] < 200.0:
            out.append(
                f"The rest after each pulse is {load['rest_ms']:g} ms, shorter than the "
                "paper's 200 ms: brain motion may not have decayed fully before the next "
                "impact."
            )
        residual = []
        for run in results.runs:
            r = residual_strain(run)
            if r is not None:
                run.info["residual_mps95_ratio_max"] = r
                residual.append((r, run.key))
        if residual and max(residual)[0] > RESIDUAL_LIMIT:
            worst, key = max(residual)
            out.append(
                f"Residual motion: at the end of a rest MPS95 was still up to "
                f"{100 * worst:.0f} % of that cycle's peak ({key}); the paper's rest assumes "
                f"< {100 * RESIDUAL_LIMIT:g} %. The next impact meets a moving brain, so "
                "damage-free models change from cycle to cycle too; loading.rest_mode = "
                "'settled' starts every impact from rest."
            )
    if results.config["head"]["source"] == "phantom":
        out.append(
            "Synthetic sphere phantom: gyral–sulcal 'pairs' are outer vs inner brain "
            "elements and carry no anatomical meaning."
        )
    return out


def _run_warnings(results) -> list[str]:
    out = []
    for run in [*results.runs, *results.references]:
        if run.info.get("attempts", 1) > 1:
            out.append(
                f"Run {run.key}: its worker died {run.info['attempts'] - 1} time(s); the run "
                "was retried from its last checkpoint (only the cycle in progress was redone)."
            )
        for r in run.info.get("refinements", []):
            where = f" in {r['where']}" if r.get("where") else ""
            out.append(
                f"Run {run.variant}/{run.case}: cycle {r['cycle']} diverged at "
                f"{r['t_s'] * 1e3:.1f} ms{where} and was rerun from its start with the time step "
                f"halved to {r['dt_s'] * 1e6:.3g} µs (kept for the rest of the run): large "
                "deformation shrinks the stable step."
            )
        if run.info.get("threads") == "mixed":
            out.append(
                f"Run {run.variant}/{run.case} was resumed with another --jobs mode (one core "
                "vs all cores) than it ran with before: from the resumed cycle on it agrees "
                "with an uninterrupted run to floating-point rounding only (CMPS95 ≈ 1 % after "
                "a few 200 ms cycles at 6 mm), not bit for bit."
            )
        if run.status != "complete":
            out.append(
                f"Run {run.variant}/{run.case} stopped after {run.n_done} of "
                f"{run.n_cycles} cycles: {run.error or run.status}."
            )
    return out
