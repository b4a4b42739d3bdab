"""Shared test configuration: markers for slow and GPU tests, both precisions.

Every test starts in the production precision, float32 with JAX's x64 mode off, as a
user's run does. A test runs in float64 when it asks for it: the ``dtype`` fixture's
``"float64"`` case, the ``float64`` marker, or an explicit ``dtype="float64"``, which
switches x64 on for that test only (the fixture below resets it afterwards).
"""

import os
import tempfile

# One persistent compilation cache for the whole session (set before JAX starts): the
# pytest-xdist workers, the studies' worker processes (--jobs, Dask) and the CLI
# subprocesses all inherit it, so a program compiled in one process is loaded by the
# others. Compilation is most of the suite's time (the tiny study: 41 s cold, 18 s from
# the cache). A test module must not point JAX at a cache of its own.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="headimpact-jax-"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
# Each xdist worker has about one core of its own, so it runs XLA single-threaded as a
# study's --jobs worker does, and with the same XLA_FLAGS (the cache key includes them):
# the worker processes of the --jobs and Dask tests then load what the test process
# compiled. Under `-n 0` (one process) the suite runs on every core, as `headimpact run`;
# only there do the --jobs and Dask tests compare a multi-threaded in-process run with
# single-threaded workers (under xdist both sides are single-threaded).
if os.environ.get("PYTEST_XDIST_WORKER"):
    from headimpact.study.execute._threads import worker_environment

    os.environ.update(worker_environment())

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from headimpact.precision import set_precision  # noqa: E402


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="run tests marked slow")


def _has_gpu() -> bool:
    try:
        return any(d.platform == "gpu" for d in jax.devices())
    except RuntimeError:
        return False


def pytest_collection_modifyitems(config, items):
    # every test module is imported by now: none may have moved JAX to a cache of its own
    # (one did, and every xdist worker then compiled the whole suite for itself)
    cache = jax.config.jax_compilation_cache_dir
    if cache != os.environ["JAX_COMPILATION_CACHE_DIR"]:
        raise pytest.UsageError(
            f"a test module set jax_compilation_cache_dir = {cache!r}; the suite shares "
            f"{os.environ['JAX_COMPILATION_CACHE_DIR']!r} (tests/conftest.py): remove the override"
        )
    skip_slow = pytest.mark.skip(reason="slow: use --runslow")
    skip_gpu = pytest.mark.skip(reason="no GPU")
    gpu = _has_gpu()
    for item in items:
        if "slow" in item.keywords and not config.getoption("--runslow"):
            item.add_marker(skip_slow)
        if "gpu" in item.keywords and not gpu:
            item.add_marker(skip_gpu)


@pytest.fixture(params=["float32", "float64"])
def dtype(request):
    """Working precision of a test (numpy dtype name)."""
    return request.param


@pytest.fixture(autouse=True)
def _production_precision(request):
    """float32 with x64 off unless the test asks for float64; reset after every test."""
    callspec = getattr(request.node, "callspec", None)
    param = callspec.params.get("dtype") if callspec is not None else None
    wants64 = "float64" in request.keywords or (param is not None and np.dtype(param) == np.float64)
    jax.config.update("jax_enable_x64", wants64)
    set_precision("float64" if wants64 else "float32")
    yield
    jax.config.update("jax_enable_x64", False)
    set_precision("float32")


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """The built-in tiny study, run once through the CLI (float64, as its file says)."""
    from headimpact.cli import main

    out = tmp_path_factory.mktemp("tiny") / "study"
    assert main(["run", "tiny", "--out", str(out), "--quiet"]) == 0
    return out
