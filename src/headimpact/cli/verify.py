"""``headimpact verify NAME``: a voxel model against its exact transient response.

Example::

    headimpact verify shear-slab --resolution 6 --out verify-slab
    headimpact verify torsion-sphere --resolution 6 --smooth --out verify-sphere
"""

from __future__ import annotations

import argparse

from headimpact.errors import ParameterError

__all__ = ["add_arguments", "run"]

_NAMES = ("shear-slab", "torsion-sphere")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``verify``."""
    parser.add_argument("name", metavar="NAME", help="body: " + " or ".join(_NAMES))
    parser.add_argument(
        "--resolution", type=float, default=6.0, metavar="MM", help="element edge in mm (6)"
    )
    parser.add_argument("--out", default=".", metavar="DIR", help="output directory (.)")
    parser.add_argument(
        "--t-end", type=float, default=215.0, metavar="MS", help="end of the run in ms (215)"
    )
    parser.add_argument(
        "--sample", type=float, default=1.0, metavar="MS", help="MPS95 sample interval, ms (1)"
    )
    parser.add_argument(
        "--smooth",
        action="store_true",
        help="torsion-sphere: interface nodes moved onto the smooth spheres (default: voxels)",
    )
    parser.add_argument(
        "--csf-rows",
        type=int,
        default=0,
        metavar="N",
        help="resolve the CSF layer in N rows across its thickness (0: voxels; 6-8 for 5 %%)",
    )
    parser.add_argument(
        "--csf-anatomical",
        action="store_true",
        help="with --csf-rows: rows the extrusion shortened run at the full layer's compliance",
    )
    parser.add_argument(
        "--csf-layer", choices=("extruded", "radial", "faired"), default="extruded",
        help="with --csf-rows: rows offset from the brain's faces (extruded); on the smoothed "
        "sphere, radial columns out to the skull's sphere (radial, the exact problem's layer); "
        "or between faired surfaces, as the head's csf_layer_shape = 'faired' (faired)",
    )  # fmt: skip
    parser.add_argument(
        "--element", default="c3d8r", metavar="NAME",
        help="element formulation: c3d8r, hex8-as or hex8-sri (c3d8r)",
    )  # fmt: skip
    parser.add_argument(
        "--precision", choices=("float32", "float64"), default="float32", help="solver precision"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _progress(enabled: bool):
    if not enabled:
        return None, None
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("solve"), BarColumn(), TextColumn("{task.fields[t]:.0f} ms"),
        TimeRemainingColumn(),
    )  # fmt: skip
    task = bar.add_task("solve", total=1.0, t=0.0)

    def update(t, t_end):
        bar.update(task, completed=t / t_end, t=t * 1e3)

    return bar, update


def run(args: argparse.Namespace) -> int:
    """Build the body, run it, compare with the exact answer, write JSON and PNG."""
    from headimpact.verify import compare, make_body, prepare_output, run_fe, write_verification

    if args.name not in _NAMES:
        raise ParameterError(
            "NAME", args.name, " or ".join(_NAMES), "e.g. headimpact verify shear-slab"
        )
    if not args.t_end > 0:
        raise ParameterError("--t-end", args.t_end, "> 0 ms")
    if not 0 < args.sample <= 5:
        raise ParameterError("--sample", args.sample, "0 < interval <= 5 ms")
    if args.smooth and args.name != "torsion-sphere":
        raise ParameterError("--smooth", True, "only with torsion-sphere (the slab is flat)")
    from headimpact.solver.elements import make_element

    make_element(args.element)  # a wrong name is refused before the body is built
    h = args.resolution * 1e-3
    body = make_body(args.name, h, smooth=args.smooth, csf_rows=args.csf_rows,
                     csf_anatomical=args.csf_anatomical, csf_layer=args.csf_layer)  # fmt: skip
    prepare_output(args.out)
    bar, update = _progress(not args.quiet)
    if bar is not None:
        bar.start()
    try:
        fe = run_fe(
            body,
            args.t_end * 1e-3,
            sample_interval=args.sample * 1e-3,
            dtype=args.precision,
            progress=update,
            element=args.element,
        )
    finally:
        if bar is not None:
            bar.stop()
    comparison = compare(fe, body.exact(args.t_end * 1e-3))
    path = write_verification(args.out, body, fe, comparison, h, smooth=args.smooth)
    s = comparison.summary
    print(
        f"{args.name} at {args.resolution:g} mm "
        f"({fe.info['elements']} {fe.info['element']} elements, "
        f"dt {fe.info['dt_s'] * 1e6:.2f} µs, {fe.info['wall_time_s']:.0f} s): "
        f"peak MPS95 FE {s['peak_mps95_fe']:.4g} at {s['time_of_peak_fe_s'] * 1e3:.0f} ms, "
        f"exact {s['peak_mps95_exact']:.4g} at {s['time_of_peak_exact_s'] * 1e3:.0f} ms; "
        f"RMS difference {100 * s['rms_difference_over_exact_peak']:.1f} % of the exact peak"
    )
    print(f"wrote {path} and {path.with_suffix('.png')}")
    return 0
