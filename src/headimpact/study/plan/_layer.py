r"""Keep the brain's time step with a resolved CSF layer: cap the layer's bulk modulus.

A CSF layer resolved across its thickness (``[head] csf_layer_rows = N``,
:func:`headimpact.geometry.resolve_layer`) has rows t/N thick (0.75 mm for the
built-in head's 3 mm and N = 4), so its dilatational wave (1450 m/s) would set a
step 6–8 times smaller than the brain's at 4–6 mm. The layer's response that
matters is shear (its shear wave, 0.69 m/s, is what the rows resolve), so its
bulk modulus is lowered until its dilatational step equals the brain's:

.. math::
    c_{\mathrm{CSF}} \le c_{\mathrm{ref}}\,\frac{t/N}{h},

with h the brain's element size and c_ref the speed that sets the brain's step:
the solver's wave-speed cap when there is one (``"auto"``: the membranes'), else
the fastest brain-bulk material. The CSF stays nearly incompressible (K/μ ≥ 100
is enforced by :func:`headimpact.materials.cap_wave_speed`; at 6 mm K/μ ≈ 4·10⁴
uncapped, 3·10³ with the auto cap). The shear slab, whose exact answer does not
depend on K, checks the layer with this cap: peak MPS95 within 0.5 % (8 rows)
and 2 % (6 rows) of exact with the brain at 6 mm (``benchmarks/NOTES.md``).
"""

from __future__ import annotations

from dataclasses import replace

from headimpact.study._data import SolverOptions, Variant

__all__ = ["layer_variants"]


def layer_variants(
    variants: dict[str, Variant], layer: dict | None, resolution_mm: float, options: SolverOptions
) -> tuple[dict[str, Variant], dict | None]:
    """Variants with the CSF capped for a resolved layer (module docstring), and what was done.

    ``layer``: the head's ``csf_layer`` report (None: a voxel CSF, nothing to do).
    Returns (variants, provenance entry or None).
    """
    from headimpact.materials import auto_wave_speed_cap, cap_layer
    from headimpact.regions import BRAIN_BULK

    if not layer:
        return variants, None
    row = layer["thickness_m"] / layer["rows"]
    h = resolution_mm * 1e-3
    out, record = {}, {"rows": layer["rows"], "thickness_m": layer["thickness_m"]}
    for name, variant in variants.items():
        mats = variant.materials
        if options.wave_speed_cap == "auto":
            ref = auto_wave_speed_cap(mats)
        elif options.wave_speed_cap is not None:
            ref = float(options.wave_speed_cap)
        else:
            ref = max(mats[r].wave_speed() for r in BRAIN_BULK if r in mats)
        capped, report = cap_layer(mats, "csf", row, h, ref)
        out[name] = replace(variant, materials=capped)
        record[name] = {"reference_speed_m_s": ref, **report.as_dict()}
    return out, record
