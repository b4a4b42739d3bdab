"""``headimpact run STUDY_OR_FILE --out DIR``: run a study and write its results."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``run`` options to ``parser``."""
    from headimpact.study import builtin_studies

    parser.add_argument(
        "study",
        metavar="STUDY_OR_FILE",
        help=f"built-in study name ({', '.join(builtin_studies())}) or a study TOML file",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="results directory")
    add_common_arguments(parser)


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``run`` and ``demo``."""
    parser.add_argument(
        "--resolution",
        type=float,
        metavar="MM",
        help="element size in mm (overrides head.resolution_mm)",
    )
    parser.add_argument("--device", choices=("cpu", "gpu"), help="JAX device")
    parser.add_argument("--precision", choices=("float32", "float64"), help="working precision")
    parser.add_argument(
        "--resume", action="store_true", help="continue a killed run from its last checkpoint"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace the study in DIR (kept in DIR/replaced-study until the new one completes)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="runs at once on a local Dask cluster of N worker processes, one CPU core each "
        "(faster than 1 on a CPU for coarse meshes); default 1: one run after the other in "
        "this process on all cores",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster (e.g. tcp://host:8786) whose workers share DIR "
        "(overrides execution.scheduler); see README for Slurm and GPU workers",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    """Load, validate and run the study; print where the results went."""
    from headimpact.study import apply_overrides, load_config, run_study

    config = apply_overrides(
        load_config(args.study),
        resolution=args.resolution,
        device=args.device,
        precision=args.precision,
    )
    results = run_study(
        config,
        args.out,
        resume=args.resume,
        force=args.force,
        progress=not args.quiet,
        jobs=args.jobs,
        scheduler=args.scheduler,
    )
    print(results.describe())
    _print_warnings(results.warnings)
    return 0 if results.complete else 1


def _print_warnings(warnings: list[str]) -> None:
    """The report's warnings, on the console too (numerics, loading, risk coefficients)."""
    import textwrap

    if warnings:
        print(f"warnings ({len(warnings)}, also in report.html and summary.json):")
    for w in warnings:
        print(textwrap.fill(w, width=100, initial_indent="  - ", subsequent_indent="    "))
