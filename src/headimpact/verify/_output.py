"""Files of a verification run: ``<body>.json`` (curves, parameters, summary) and a PNG."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from headimpact.errors import InputError

__all__ = ["prepare_output", "write_verification", "plot_verification"]


def _provenance() -> dict:
    from headimpact.geometry._writers import _provenance as geometry_provenance

    return geometry_provenance()


def prepare_output(out_dir) -> Path:
    """Create ``out_dir`` if needed and check it is writable (before a long run)."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".headimpact-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(
            f"cannot write to --out {str(out)!r} ({exc.strerror or exc}); "
            "choose a writable directory"
        ) from None
    return out


def write_verification(out_dir, body, fe, comparison, resolution: float, **extra) -> Path:
    """Write ``<out_dir>/<shear_slab|torsion_sphere>.json`` and the PNG of both curves.

    Parameters
    ----------
    out_dir : path
        Directory, created if missing.
    body, fe, comparison
        From :func:`headimpact.verify.verify`.
    resolution : float
        Element edge, m.
    **extra
        More top-level entries (e.g. ``smooth``).

    Returns
    -------
    Path of the JSON file.
    """
    from headimpact.verify._run import BODIES

    path = prepare_output(out_dir) / BODIES[body.name]
    record = {
        "body": body.name,
        "time_s": [float(t) for t in comparison.time],
        "mps95_fe": [float(v) for v in comparison.mps95_fe],
        "mps95_exact": [float(v) for v in comparison.mps95_exact],
        "parameters": body.parameters,
        "summary": comparison.summary,
        "resolution_m": float(resolution),
        "resolution_mm": float(resolution) * 1e3,
        **_provenance(),  # fe.info's revision, taken when the run started, wins
        **fe.info,
        **extra,
    }
    path.write_text(json.dumps(record, indent=1))
    plot_verification(comparison, path.with_suffix(".png"), title=_title(body, resolution, extra))
    return path


def _title(body, resolution, extra):
    """The figure's title: the body, its voxels and how its CSF is meshed."""
    kind = " smoothed" if extra.get("smooth") else ""
    layer = body.parameters.get("csf_layer", "voxels")
    csf = "" if layer == "voxels" else f", CSF in {body.parameters['csf_rows']} {layer} rows"
    return f"{body.name}: {resolution * 1e3:g} mm{kind} voxels{csf} vs exact (small strain)"


def plot_verification(comparison, path, title: str = "") -> Path:
    """PNG of FE and exact MPS95 against time (ms)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    t = np.asarray(comparison.time) * 1e3
    ax.plot(t, comparison.mps95_exact, color="black", lw=1.6, label="exact")
    ax.plot(t, comparison.mps95_fe, color="tab:red", lw=1.2, label="FE (voxel model)")
    s = comparison.summary
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("MPS95")
    ax.set_title(title, fontsize=9)
    ax.text(
        0.98,
        0.95,
        f"peak FE/exact {s['peak_ratio_fe_over_exact']:.3f}\n"
        f"RMS diff / exact peak {s['rms_difference_over_exact_peak']:.3f}",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=8,
    )
    ax.legend(loc="center right", fontsize=8)
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(bottom=0)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
