"""Every metric of a study's ``summary.json`` and ``cycles.csv``, flat, for regression tests.

``python tests/tiny_regression.py`` runs the built-in ``tiny`` study in float32 and
float64 and writes ``tests/data/tiny_regression.json``: the reference that
``tests/test_study_regression.py`` compares a refactored study against. Write it
only from a commit whose numbers are the ones to keep.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import platform
import subprocess
import sys
from pathlib import Path

REFERENCE = Path(__file__).parent / "data" / "tiny_regression.json"

#: Entries that say how and when a study ran, not what it computed (the warnings are
#: report text: the redesign made the time-step one name the adaptive step's range).
_NOT_RESULTS = {"provenance", "config", "warnings"}
_RUN_TIMING = {"build_s", "solve_s", "threads", "attempts"}


def cpu_model() -> str:
    """``lscpu``'s model name and its vector ISA (the CPU decides FMA contraction and which
    SIMD kernels run, hence the last digits).

    The model name alone is not enough: two "AMD EPYC" machines, one with AVX-512, gave
    float32 histories 2.4e-3 apart with the same code. So the name carries a short hash of
    the CPU's ``avx*``, ``fma*`` and ``amx*`` flags.
    """
    name = platform.processor() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                name = line.split(":", 1)[1].strip()
    except OSError:
        pass
    try:
        flags = next(ln for ln in Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("flags")).split(":", 1)[1].split()  # fmt: skip
    except (OSError, StopIteration):
        return name
    isa = sorted(f for f in flags if f.startswith(("avx", "fma", "amx")))
    return f"{name} (ISA {hashlib.sha1(' '.join(isa).encode()).hexdigest()[:8]})"


def _flatten(value, path: str, out: dict) -> None:
    if isinstance(value, dict):
        for k in sorted(value):
            _flatten(value[k], f"{path}.{k}" if path else str(k), out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _flatten(v, f"{path}[{i}]", out)
    else:
        out[path] = value


def study_metrics(out: Path) -> dict[str, object]:
    """Path -> value of every result in ``out/summary.json`` and ``out/cycles.csv``."""
    summary = json.loads((Path(out) / "summary.json").read_text())
    flat: dict[str, object] = {}
    for key, value in summary.items():
        if key in _NOT_RESULTS:
            continue
        if key == "runs":
            value = [{k: v for k, v in run.items() if k not in _RUN_TIMING} for run in value]
        _flatten(value, key, flat)
    with open(Path(out) / "cycles.csv", newline="") as fh:
        for i, row in enumerate(csv.DictReader(fh)):
            for k, v in row.items():
                flat[f"cycles.csv[{i}].{k}"] = v
    return flat


def results_only(flat: dict) -> dict:
    """``flat`` without the entries :func:`study_metrics` leaves out (an older reference's)."""
    return {k: v for k, v in flat.items() if k.split("[")[0].split(".")[0] not in _NOT_RESULTS}


def differences(have: dict, want: dict, rtol: float = 0.0) -> list[str]:
    """Entries of ``want`` that ``have`` lacks or differs in (exactly when ``rtol`` is 0).

    Entries only ``have`` has (a new record key) are not differences.
    """
    out = [f"{k}: missing" for k in want if k not in have]
    for k in want:
        if k not in have:
            continue
        a, b = have[k], want[k]
        if a == b:
            continue
        try:
            fa, fb = float(a), float(b)
        except (TypeError, ValueError):
            out.append(f"{k}: {a!r} != {b!r}")
            continue
        same_nan = math.isnan(fa) and math.isnan(fb)
        if not same_nan and not (rtol and math.isclose(fa, fb, rel_tol=rtol, abs_tol=rtol)):
            out.append(f"{k}: {a!r} != {b!r}")
    return out


def main() -> int:  # pragma: no cover (writes the reference)
    import tempfile

    from headimpact.cli import main as cli

    ref = {"cpu": cpu_model(), "machine": platform.machine()}
    for precision in ("float32", "float64"):
        out = Path(tempfile.mkdtemp()) / precision
        assert cli(["run", "tiny", "--out", str(out), "--precision", precision, "--quiet"]) == 0
        ref[precision] = study_metrics(out)
    REFERENCE.write_text(json.dumps(ref, indent=0, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE} ({ref['cpu']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
