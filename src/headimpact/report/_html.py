"""``report.html``: one self-contained page (figures embedded as base64 PNG)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["write_report"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.2em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:1.8em}
table{border-collapse:collapse;font-size:.85em;margin:.6em 0}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}
.warn{background:#fff4e5;border-left:4px solid #e69f00;padding:.5em 1em;margin:.4em 0}
.err{background:#fdecea;border-left:4px solid #d55e00;padding:.5em 1em;margin:.4em 0}
figure{margin:1em 0}figcaption{font-size:.85em;color:#555}img{max-width:100%}
.small{font-size:.85em;color:#555}
"""

_CYCLE_VIEW = [
    ("variant", "variant", None), ("case", "case", None), ("cycle", "cycle", "d"),
    ("peak_wx", "ω<sub>x</sub> (rad/s)", ".3g"), ("peak_wy", "ω<sub>y</sub> (rad/s)", ".3g"),
    ("peak_wz", "ω<sub>z</sub> (rad/s)", ".3g"), ("ubric", "UBrIC", ".3f"),
    ("bric", "BrIC", ".3f"), ("mps95_peak", "peak MPS95", ".4f"), ("cmps95", "CMPS95", ".4f"),
    ("csdm15", "CSDM15", ".4f"), ("cmpsr95", "CMPSR95 (1/s)", ".3g"),
    ("p_cmps95", "P(CMPS95)", ".3f"), ("p_csdm15", "P(CSDM15)", ".3f"),
    ("p_ubric", "P(UBrIC)", ".3f"), ("p_atleast1_cmps95", "P≥1 (CMPS95)", ".3f"),
]  # fmt: skip


def _view(spec: str) -> list[tuple[str, str, str | None]]:
    """Columns from ``"key|title|format; ..."`` (format empty: text, left-aligned)."""
    out = []
    for item in spec.split(";"):
        key, title, fmt = (x.strip() for x in item.split("|"))
        out.append((key, title, fmt or None))
    return out


#: (title, results attribute or callable, columns) of the report's tables, in order.
_SECTIONS = (
    ("Risk curves", "risk_curves",
     "name|name|; predictor|predictor|; formula|formula|; source|source|; "
     "confidence|confidence|"),
    ("Per-cycle results", "cycles", None),
    ("Strain rate, first vs last cycle", "strain_rate",
     "variant|variant|; case|case|; cmpsr95_first|CMPSR95 c1 (1/s)|.3g; "
     "cmpsr95_last|CMPSR95 last (1/s)|.3g; csrdm40_first|CSRDM40 c1|.3f; "
     "csrdm40_last|CSRDM40 last|.3f; csrdm50_first|CSRDM50 c1|.3f; "
     "csrdm50_last|CSRDM50 last|.3f"),
    ("Regional damage evolution", lambda r: [x for x in r.regions if x.get("cycle") == 0],
     "variant|variant|; case|case|; region|region|; k|k (1/cycle)|.3g; k_se|± se|.2g; "
     "A|A|.3g; b|b|.3g; d|d|.3g; fit_ok|converged|"),
    ("Gyral vs sulcal (paired t-tests)", "gyral_sulcal_stats",
     "variant|variant|; case|case|; quantity|quantity|; cycle|cycle|d; n|n|d; "
     "mean_gyral|mean gyral|.4g; mean_sulcal|mean sulcal|.4g; t|t|.3g; p|p|.3g; "
     "effect_size|d<sub>z</sub>|.3g"),
    ("CORA ratings", lambda r: r.validation.get("cora", []),
     "variant|variant|; signal|signal|; cora|CORA|.3f; rating|rating|"),
)  # fmt: skip


def _sections(results):
    for title, source, spec in _SECTIONS:
        rows = source(results) if callable(source) else getattr(results, source)
        yield title, rows, _CYCLE_VIEW if spec is None else _view(spec)


_CAPTIONS = {
    "mps95_histories": "95th-percentile maximum principal logarithmic strain over the brain "
    "bulk vs time, all variants overlaid; grey lines mark cycle starts.",
    "cmps95_csdm15_vs_cycle": "Cycle peak strain CMPS95 and cumulative strain damage measure "
    "CSDM15 (volume fraction of brain with CMPS ≥ 0.15) per cycle.",
    "risk_vs_cycle": "AIS2+ injury probability per cycle from each strain-based risk curve; "
    "dashed black: the kinematics-based UBrIC reference (same for every variant).",
    "p_atleast1_vs_cycle": "Probability of at least one injury over the sequence up to cycle n, "
    "P≥1 = 1 − Π(1 − p<sub>j</sub>), independent cycles.",
    "cmps_maps": "CMPS per element in the sagittal slice: variants in rows, cycles in columns.",
    "csdm_maps": "Brain elements above the CSDM threshold (dark) at the configured sagittal, "
    "coronal and axial slices: variants in rows, cycles in columns.",
    "regional_k": "Regional damage-evolution coefficient k from the fit "
    "CMPS95(n) = A(b − exp[−k(n − d)]), ± standard error, by loading direction.",
    "gyral_sulcal": "CMPS of gyral-crown vs sulcal-depth grey-matter elements per cycle "
    "(averaged over loading cases); p-values of paired t-tests.",
    "strain_rate_table": "Strain-rate measures in the first and the last cycle.",
    "validation_histories": "Validation run: MPS95/MPS50 and strained volume fractions vs time.",
    "population_risk_by_impact": "Impact log: AIS2+ risk of each impact (left) and the "
    "probability of at least one injury up to it (right) per athlete, from CMPS95 (strain, "
    "circles) and from UBrIC (kinematics only, crosses).",
    "population_strain_vs_kinematics": "Impact log: strain-based vs kinematics-only risk, "
    "per impact (left; dashed: equal) and over each athlete's impacts (right).",
    "population_amplification_vs_interval": "Impact log: CMPS95 of each impact over that of "
    "the same impact on an intact brain, against the interval since the athlete's previous "
    "impact (log scale); 1 = no amplification. Between impacts the brain is settled and its "
    "Mullins memory recovers by the preset's recovery law.",
}


def _fmt(value, spec) -> str:
    if spec is None or value in ("", None):
        return html.escape(str(value))
    try:
        return format(int(value) if spec == "d" else float(value), spec)
    except (TypeError, ValueError):
        return html.escape(str(value))


def _table(rows: list[dict], view) -> str:
    if not rows:
        return "<p class='small'>(none)</p>"
    head = "".join(f"<th class='l'>{t}</th>" if s is None else f"<th>{t}</th>" for _, t, s in view)
    body = "".join(
        "<tr>"
        + "".join(
            f"<td class='l'>{_fmt(r.get(k, ''), s)}</td>"
            if s is None
            else f"<td>{_fmt(r.get(k, ''), s)}</td>"
            for k, _, s in view
        )
        + "</tr>"
        for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _kv(pairs) -> str:
    return (
        "<table>"
        + "".join(
            f"<tr><th class='l'>{html.escape(str(k))}</th>"
            f"<td class='l'>{html.escape(str(v))}</td></tr>"
            for k, v in pairs
        )
        + "</table>"
    )


def _figure(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    stem = path.stem
    key = next((k for k in _CAPTIONS if stem == k or stem.startswith(k + "_")), stem)
    suffix = stem[len(key) + 1 :] if stem != key else ""
    caption = _CAPTIONS.get(key, "") + (f" Loading case: {html.escape(suffix)}." if suffix else "")
    return (
        f"<figure><img alt='{html.escape(stem)}' src='data:image/png;base64,{data}'>"
        f"<figcaption><b>{html.escape(stem)}</b>. {caption}</figcaption></figure>"
    )


def _model_summary(results) -> list[tuple[str, str]]:
    c, p, m = results.config, results.provenance, results.mesh
    head = c["head"]
    src = head["source"] if head["source"] != "segmentation" else head["segmentation"]
    load = c["loading"]
    if load["type"] == "single-axis":
        loading = (
            f"single-axis {', '.join(load['axes'])}; {load['cycles']} identical cycles; "
            f"{load['pulse_ms']:g} ms half-sine pulse; {load['rest_ms']:g} ms rest"
        )
    elif load["type"] == "impact-log":
        loading = (
            f"impact log {load['log']}: {len(results.athletes)} athlete runs; "
            f"{load['rest_ms']:g} ms simulated rest, then settled and recovered"
        )
    elif load["type"] == "multiaxial":
        loading = (
            f"multiaxial MMA, {load['cycles']} cycles, seed {load['seed']}, "
            f"×{load['scale']:g}, {load['rest_ms']:g} ms rest"
        )
    else:
        window = load.get("window") or {}
        part = (
            f"window {window['mode']}, {window.get('pre_ms', 10):g} ms before and "
            f"{window.get('post_ms', 40):g} ms after (per impact in the warnings)"
            if window.get("mode", "record") != "record"
            else "whole records"
        )
        loading = (
            f"measured kinematics: {', '.join(load['files'])}; {part}; {load['rest_ms']:g} ms rest"
        )
    dts = sorted({f"{r.info['dt_s'] * 1e6:.3g} µs" for r in results.runs if "dt_s" in r.info})
    if "dt_range_s" in p:
        lo, hi = p["dt_range_s"]
        dts = [f"{lo * 1e6:.3g}–{hi * 1e6:.3g} µs (adaptive; undeformed {', '.join(dts)})"]
    cap = p.get("wave_speed_cap_m_s")
    moduli = p.get("moduli", {})
    bulk = "; ".join(
        f"{r.replace('_', ' ')} K = {v['bulk_modulus'] / 1e6:.4g} MPa, ν = {v['poisson_ratio']:.5f}"
        for r, v in moduli.items()
        if r in ("white_matter", "csf", "ventricles", "falx")
    )
    return [
        ("head", f"{src} at {head['resolution_mm']:g} mm"),
        ("elements / nodes", f"{m.get('n_elements', '?')} / {m.get('n_nodes', '?')}"),
        (
            "elements per region",
            ", ".join(
                f"{k.replace('_', ' ')} {v}" for k, v in m.get("elements_per_region", {}).items()
            ),
        ),
        ("variants", ", ".join(c["variants"]["names"])),
        ("loading", loading),
        ("precision / device", f"{c['solver']['precision']} / {p.get('device', '?')}"),
        ("element", str(p.get("element", c["solver"].get("element", "?")))),
        (
            "bulk moduli used",
            (f"wave speed capped at {cap:.4g} m/s: " if cap else "as given: ") + (bulk or "?"),
        ),
        ("wave-speed cap", _cap_words(p, head, cap)),
        ("time step", ", ".join(dts) or "?"),
        ("cycle maxima", str(p.get("maxima_sampling", "every step"))),
        ("steps (all runs)", str(p.get("steps", "?"))),
        ("wall time (this session)", f"{p.get('wall_time_s', float('nan')):.1f} s"),
        (
            "solver time (all runs and sessions)",
            f"{p.get('solve_time_s', float('nan')):.1f} s",
        ),
        ("headimpact version", str(p.get("version", "?"))),
        ("git revision", str(p.get("git_revision") or "not available")),
    ]


def _cap_words(p: dict, head: dict, cap) -> str:
    """The cap and what it costs against the mesh's own error (issue 18 §4)."""
    record = p.get("wave_speed_cap_budget")
    if record is not None:
        return "by the error budget: " + record["text"]
    if not cap:
        return "off"
    if head.get("source") != "builtin":
        return (f"{cap:.4g} m/s, set in the study file (its error budget was measured on the "
                "built-in head only)")  # fmt: skip
    from headimpact.metrics import cap_budget

    return f"{cap:.4g} m/s, set in the study file; " + cap_budget(head["resolution_mm"]).text


_ATHLETE_VIEW = (
    "variant|variant|; athlete|athlete|; n_impacts|impacts|d; span_s|span (s)|.4g; "
    "max_cmps95|max CMPS95|.4f; max_amplification|max amplification|.3f; "
    "min_eta|min η|.3f; p_atleast1_cmps95|P≥1 (CMPS95)|.3f; "
    "p_atleast1_csdm15|P≥1 (CSDM15)|.3f; p_atleast1_ubric|P≥1 (UBrIC)|.3f"
)
_IMPACT_VIEW = (
    "variant|variant|; athlete|athlete|; impact|impact|d; time_s|time (s)|.4g; "
    "interval_s|interval (s)|.4g; cmps95|CMPS95|.4f; cmps95_intact|CMPS95 intact|.4f; "
    "amplification|amplification|.3f; eta_mean|η mean|.3f; p_cmps95|P(CMPS95)|.3f; "
    "p_ubric|P(UBrIC)|.3f; p_atleast1_cmps95|P≥1 (CMPS95)|.3f"
)


def _population_section(results, figures) -> list[str]:
    """The impact-log population section: the recovery assumption, athletes, impacts, figures."""
    pop = results.population
    parts = [
        "<h2>Population (impact log)</h2>",
        "<p>Each athlete's impacts, in time order, are one run. After every impact "
        f"{pop.get('rest_ms', float('nan')):g} ms of rest are simulated, the brain is then "
        "brought to rest in the skull (its material memory kept) and the softening recovers "
        "over the real interval to the next impact, which is not simulated. Amplification is "
        "an impact's CMPS95 over that of the same impact on an intact brain.</p>",
        "<div class='warn'><b>Recovery between impacts (an assumption).</b><br>"
        + "<br>".join(
            f"{html.escape(v)}: {html.escape(text)}" for v, text in pop.get("recovery", {}).items()
        )
        + "</div>",
        "<h3>Per athlete</h3>",
        _table(results.athletes, _view(_ATHLETE_VIEW)),
    ]
    parts.extend(_figure(Path(f)) for f in figures if Path(f).stem.startswith("population_"))
    parts += ["<h3>Per impact</h3>", _table(results.impacts, _view(_IMPACT_VIEW)),
              "<p class='small'>All columns, with the log's extra columns: impacts.csv and "
              "athletes.csv.</p>"]  # fmt: skip
    return parts


def _discretization_section(results) -> list[str]:
    """How far each cycle-1 paper metric is expected to be from the mesh-converged answer."""
    d = results.discretization
    if not d:
        return []
    items = "".join(f"<li>{html.escape(e['variant'])} {html.escape(e['case'])}: "
                    f"{html.escape(e['text'])}</li>" for e in d["entries"])  # fmt: skip
    return ["<h2>Discretization error (against the mesh-converged limit)</h2>",
            f"<p>{html.escape(d['statement'])}</p>", f"<ul>{items}</ul>"]  # fmt: skip


def write_report(results, out: str | Path, figures: list[Path] | None = None) -> Path:
    """Write ``report.html`` into ``out`` and return its path.

    Parameters
    ----------
    results : StudyResults
    out : path
        The study's results directory.
    figures : list of Path, optional
        PNGs to embed (default: every ``figures/*.png`` in ``out``).
    """
    out = Path(out)
    if figures is None:
        figures = sorted((out / "figures").glob("*.png"))
    c = results.config
    parts = [
        f"<h1>headimpact study: {html.escape(c['study']['name'])}</h1>",
        f"<p>{html.escape(c['study']['description'])}</p>",
    ]
    if not results.complete:
        errors = [
            f"{r.variant}/{r.case}: {r.status}, {r.n_done}/{r.n_cycles} cycles. {r.error}"
            for r in results.runs
            if r.status != "complete"
        ]
        parts.append(
            "<div class='err'><b>This study is incomplete.</b> Completed cycles are "
            "shown below.<br>" + "<br>".join(html.escape(e) for e in errors) + "</div>"
        )
    if results.warnings:
        parts.append("<h2>Warnings</h2>")
        parts.extend(f"<div class='warn'>{html.escape(w)}</div>" for w in results.warnings)
    parts += ["<h2>Model and run</h2>", _kv(_model_summary(results))]
    parts += _discretization_section(results)
    if results.impacts:
        parts += _population_section(results, figures or [])
        figures = [f for f in figures or [] if not Path(f).stem.startswith("population_")]
    for title, rows, view in _sections(results):
        if rows:
            parts += [f"<h2>{title}</h2>", _table(rows, view)]
    if figures:
        parts.append("<h2>Figures</h2>")
        parts.extend(_figure(Path(f)) for f in figures)
    parts += [
        "<h2>Files</h2><p class='small'>cycles.csv, histories.csv, regions.csv, "
        "gyral_sulcal.csv, gyral_sulcal_stats.csv, summary.json (all tables + provenance), "
        "resolved_config.toml (rerun with <code>headimpact run resolved_config.toml</code>), "
        "fields/*.pvd (ParaView), figures/*.png, checkpoints/*.npz.</p>"
    ]
    doc = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>headimpact: {html.escape(c['study']['name'])}</title>"
        f"<style>{_CSS}</style></head><body>" + "\n".join(parts) + "</body></html>"
    )
    path = out / "report.html"
    tmp = path.with_name("report.html.tmp")
    tmp.write_text(doc, encoding="utf-8")
    tmp.replace(path)
    return path
