"""A tiny study end to end through the CLI; checkpoints, resume, refusal to overwrite.

The tiny built-in study is a 6 mm voxel sphere phantom (brain in CSF in a
rigid shell), two identical short sagittal cycles, Mullins vs HE. Building the
solver (stable step, JIT compilation) dominates its cost; the runner keeps the
solvers of the last study in memory, so the runs below after the first reuse
them (and the suite's one persistent compilation cache, tests/conftest.py, helps
across processes).
"""

import csv
import json

import meshio
import numpy as np
import pytest

from headimpact.cli import main
from headimpact.errors import CheckpointError, ConfigError
from headimpact.study import RunRecord, StudyResults, load_config, run_study
from headimpact.study.finalise import CYCLE_COLUMNS

#: |CMPS95(2)/CMPS95(1) - 1| of the damage-free HE brain under identical cycles. The
#: phantom's brain sphere keeps ringing through the tiny study's 6 ms rest (only the
#: CSF is viscous), so cycle 2 starts from residual motion: measured -12 %.
HE_CHANGE_BOUND = 0.15


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_tiny_study_writes_every_file(tiny):
    for name in (
        "resolved_config.toml",
        "cycles.csv",
        "histories.csv",
        "regions.csv",
        "gyral_sulcal.csv",
        "gyral_sulcal_stats.csv",
        "summary.json",
        "report.html",
        "fields/mullins_sagittal.pvd",
        "fields/he_sagittal_c02.vtu",
        "checkpoints/mullins_sagittal.npz",
        "figures/cmps95_csdm15_vs_cycle.png",
        "figures/mps95_histories.png",
        "figures/risk_vs_cycle.png",
        "figures/p_atleast1_vs_cycle.png",
        "figures/cmps_maps_sagittal.png",
        "figures/csdm_maps_sagittal.png",
        "figures/gyral_sulcal.png",
        "figures/strain_rate_table.png",
    ):
        assert (tiny / name).is_file(), name
    with open(tiny / "cycles.csv") as fh:
        assert fh.readline().strip() == ",".join(CYCLE_COLUMNS)
    rows = _rows(tiny / "cycles.csv")
    assert [(r["variant"], r["cycle"]) for r in rows] == [
        ("mullins", "1"),
        ("mullins", "2"),
        ("he", "1"),
        ("he", "2"),
    ]
    for r in rows:
        values = {k: float(r[k]) for k in CYCLE_COLUMNS[3:]}
        assert all(np.isfinite(v) for v in values.values()), r
        assert 0.005 < values["cmps95"] < 0.5 and 0 <= values["csdm15"] <= 1
        assert values["cmpsr95"] > 0 and 0 <= values["p_cmps95"] <= 1
        assert values["peak_wy"] == pytest.approx(36.0, rel=1e-6)
        assert values["peak_wx"] == 0 and values["ubric"] > 0 and values["bric"] > 0
        assert values["p_atleast1_cmps95"] >= values["p_cmps95"] * (1 - 1e-12)
    cm = {(r["variant"], int(r["cycle"])): float(r["cmps95"]) for r in rows}
    # damage-free brain: identical cycles give (nearly) identical cycle strain
    assert abs(cm["he", 2] / cm["he", 1] - 1) < HE_CHANGE_BOUND
    # Mullins brain softens: never less strain in the second identical cycle
    assert cm["mullins", 2] >= cm["mullins", 1]
    assert cm["mullins", 2] / cm["mullins", 1] > cm["he", 2] / cm["he", 1]


def test_tiny_study_summary_fields_and_report(tiny):
    summary = json.loads((tiny / "summary.json").read_text())
    prov = summary["provenance"]
    for key in (
        "version",
        "git_revision",
        "device",
        "precision",
        "wall_time_s",
        "solve_time_s",
        "n_elements",
        "dt_s",
        "steps",
    ):
        assert key in prov
    assert summary["complete"] and prov["steps"] > 0 and prov["wall_time_s"] > 0
    assert len(summary["cycles"]) == 4 and summary["config"]["study"]["name"] == "tiny"
    vtu = meshio.read(tiny / "fields" / "mullins_sagittal_c01.vtu")
    cmps = vtu.cell_data["cmps"][0]
    assert len(cmps) == summary["mesh"]["n_elements"]
    brain = vtu.cell_data["region"][0] == 2
    assert np.all(cmps[brain] >= 0) and np.nanmax(cmps[brain]) > 0.01
    assert np.all(vtu.cell_data["eta"][0][brain] <= 1.0 + 1e-6)
    pvd = (tiny / "fields" / "mullins_sagittal.pvd").read_text()
    assert "mullins_sagittal_c01.vtu" in pvd and "mullins_sagittal_c02.vtu" in pvd
    hist = _rows(tiny / "histories.csv")
    assert {"time_s", "mps95", "mpsr95", "kinetic", "internal", "hourglass"} <= set(hist[0])
    html = (tiny / "report.html").read_text()
    assert "PROVISIONAL" in html and "Hourglass energy" in html and "time step" in html
    assert prov["maxima_sampling"] == "per-element cycle maxima are tracked at every step"
    assert "cycle maxima" in html and prov["maxima_sampling"] in html
    assert html.count("data:image/png;base64,") >= 8
    back = StudyResults.load(tiny)
    assert back.complete and len(back.cycles) == 4


def test_finished_study_is_not_overwritten(tiny, capsys):
    before = (tiny / "cycles.csv").read_bytes()
    assert main(["run", "tiny", "--out", str(tiny), "--quiet"]) == 1
    assert "--force" in capsys.readouterr().err
    assert (tiny / "cycles.csv").read_bytes() == before


class _Killed(Exception):
    pass


def _kill_after_first_checkpoint(run, k):
    raise _Killed(f"killed after {run.key} cycle {k}")


def test_settled_rest_leaves_only_the_material_memory(tmp_path):
    config = load_config("tiny")
    config["loading"]["rest_mode"] = "settled"
    config["output"].update(vtu=False, figures=False)
    run_study(config, tmp_path / "settled", progress=False)
    rows = _rows(tmp_path / "settled" / "cycles.csv")
    cm = {(r["variant"], int(r["cycle"])): float(r["cmps95"]) for r in rows}
    # each pulse starts from rest: the damage-free brain repeats itself exactly
    assert abs(cm["he", 2] / cm["he", 1] - 1) < 1e-6
    # and the Mullins brain's growth is the softening alone
    assert cm["mullins", 2] / cm["mullins", 1] > 1.02
    report = (tmp_path / "settled" / "report.html").read_text()
    assert "settled" in report


def test_diverged_cycle_is_rerun_with_a_halved_step(tiny, tmp_path, monkeypatch):
    import headimpact.solver._solver as solver_module

    real = solver_module.stable_step
    # 3x the stable step: the first solver diverges, dt/2 (0.9x) may, dt/4 must not
    monkeypatch.setattr(solver_module, "stable_step", lambda *a: 3.0 * real(*a))
    config = load_config("tiny")
    config["variants"]["names"] = ["he"]
    config["output"].update(vtu=False, figures=False)
    res = run_study(config, tmp_path / "refined", progress=False)
    (run,) = res.runs
    assert run.status == "complete" and run.info["refinements"]
    assert run.info["refinements"][0]["cycle"] == 1
    header = json.loads(
        str(np.load(tmp_path / "refined" / "checkpoints" / "he_sagittal.npz")["__header__"])
    )
    assert header["refine"] == run.info["refine"] >= 1
    ref = {int(r["cycle"]): float(r["cmps95"]) for r in _rows(tiny / "cycles.csv")
           if r["variant"] == "he"}  # fmt: skip
    got = {int(r["cycle"]): float(r["cmps95"]) for r in _rows(tmp_path / "refined" / "cycles.csv")}
    for c in ref:
        assert abs(got[c] / ref[c] - 1) < 0.01
    assert any("halved" in w for w in res.warnings)
    # the warning says where it diverged, and the heartbeat said so while the run went on
    assert any("halved" in w and " in element " in w for w in res.warnings)
    beat = json.loads((tmp_path / "refined" / "checkpoints" / "he_sagittal.heartbeat.json")
                      .read_text())  # fmt: skip
    assert [r["cycle"] for r in beat["refinements"]] == [
        r["cycle"] for r in run.info["refinements"]
    ]
    assert beat["refinements"][0]["where"].startswith("element ")
    assert "the step was set by element " in beat["refinements"][0]["where"]


def test_resume_after_kill_equals_uninterrupted_run(tiny, tmp_path):
    config = load_config("tiny")
    out = tmp_path / "killed"
    with pytest.raises(_Killed):
        run_study(config, out, progress=False, on_cycle=_kill_after_first_checkpoint)
    assert (out / "checkpoints" / "mullins_sagittal.npz").is_file()
    assert not (out / "summary.json").exists()
    with pytest.raises(ConfigError, match="--resume"):
        run_study(config, out, progress=False)  # an unfinished run is not silently redone
    from headimpact.study._archive import load_checkpoint

    header, _ = load_checkpoint(out / "checkpoints" / "mullins_sagittal.npz", {})
    resumed = run_study(config, out, resume=True, progress=False)
    assert resumed.complete and resumed.provenance["resumed"]
    # The solver time of the killed session is carried over, not forgotten.
    assert resumed.runs[0].info["solve_s"] > header["solve_s"] > 0
    assert resumed.provenance["solve_time_s"] >= resumed.runs[0].info["solve_s"]
    assert _rows(out / "cycles.csv") == _rows(tiny / "cycles.csv")
    for key in ("mullins_sagittal", "he_sagittal"):
        a = np.load(out / "fields" / "cycle_fields.npz")[f"{key}/cmps"]
        b = np.load(tiny / "fields" / "cycle_fields.npz")[f"{key}/cmps"]
        np.testing.assert_array_equal(a, b)


def _fail_on_advance(monkeypatch, n: int, exc: BaseException | None) -> list:
    """Make the ``n``-th call of ``Solver.advance`` (one segment of a cycle) raise ``exc``.

    Returns the list that gets one item per call (count the segments run).
    """
    from headimpact.solver import Solver

    real, calls = Solver.advance, []

    def advance(self, *args, **kwargs):
        calls.append(1)
        if exc is not None and len(calls) == n:
            raise exc
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Solver, "advance", advance)
    return calls


def _header(path):
    from headimpact.study._archive import load_checkpoint

    return load_checkpoint(path, {})[0]


def _he_only():
    """The tiny study with its HE run alone (as in the tiny study, bit for bit)."""
    config = load_config("tiny")
    config["variants"]["names"] = ["he"]
    config["output"].update(vtu=False, figures=False, report=False)
    return config


def _he_rows(out):
    return [r for r in _rows(out / "cycles.csv") if r["variant"] == "he"]


# The tiny cycles are 10 ms, advanced in segments of 10 output intervals (5 ms): the
# 2nd segment is the second half of cycle 1, the 3rd the first half of cycle 2.
@pytest.mark.parametrize("segment, cycles_done, t_ms", [(2, 0, 5.0), (4, 1, 15.0)])
def test_a_run_killed_inside_a_cycle_resumes_from_its_timed_checkpoint(
    tiny, tmp_path, monkeypatch, segment, cycles_done, t_ms
):
    config = _he_only()
    config["execution"]["checkpoint_minutes"] = 1e-9  # a checkpoint at every segment end
    out = tmp_path / "killed_inside"
    with monkeypatch.context() as m:
        _fail_on_advance(m, segment, _Killed("killed inside a cycle"))
        with pytest.raises(_Killed):
            run_study(config, out, progress=False)
    header = _header(out / "checkpoints" / "he_sagittal.npz")
    assert header["cycles_done"] == cycles_done
    assert header["mid_t_s"] == pytest.approx(t_ms * 1e-3)
    assert header["steps"] > 0 and header["solve_s"] > 0
    with monkeypatch.context() as m:
        calls = _fail_on_advance(m, 0, None)
        resumed = run_study(config, out, resume=True, progress=False)
    assert resumed.complete
    # 2 cycles x 2 segments, less those done before the kill
    assert len(calls) == 4 - (segment - 1)
    # the same steps as the uninterrupted run, bit for bit
    assert _he_rows(out) == _he_rows(tiny)
    a = np.load(out / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    np.testing.assert_array_equal(
        a, np.load(tiny / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    )
    steps = {
        r["variant"]: r["steps"] for r in json.loads((tiny / "summary.json").read_text())["runs"]
    }
    assert resumed.runs[0].info["steps"] == steps["he"]


def test_ctrl_c_inside_a_cycle_keeps_the_cycle_so_far_in_float32(tmp_path, monkeypatch):
    # in the production precision, against an uninterrupted float32 run of the same study
    config = _he_only()
    config["solver"]["precision"] = "float32"
    assert config["execution"]["checkpoint_minutes"] == 30.0  # no timed checkpoint falls due
    ref = tmp_path / "uninterrupted"
    run_study(config, ref, progress=False)
    out = tmp_path / "ctrl_c_inside"
    with monkeypatch.context() as m:
        _fail_on_advance(m, 2, KeyboardInterrupt())
        with pytest.raises(KeyboardInterrupt):
            run_study(config, out, progress=False)
    header = _header(out / "checkpoints" / "he_sagittal.npz")
    assert (header["cycles_done"], header["mid_t_s"]) == (0, pytest.approx(5e-3))
    assert run_study(config, out, resume=True, progress=False).complete
    assert _he_rows(out) == _he_rows(ref)
    a = np.load(out / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    assert a.dtype == np.float32
    np.testing.assert_array_equal(
        a, np.load(ref / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    )


def test_a_stop_inside_a_segment_keeps_every_output_reached(tmp_path, monkeypatch):
    """Ctrl-C at an output in the middle of a 5 ms segment (float32): the checkpoint holds
    the cycle up to that output, not to the segment's start, and the resumed run takes the
    uninterrupted run's steps bit for bit."""
    from headimpact.study.execute._heartbeat import Heartbeat

    config = _he_only()
    config["solver"]["precision"] = "float32"
    ref = tmp_path / "uninterrupted"
    run_study(config, ref, progress=False)
    real, seen = Heartbeat.update, []

    def update(self, t_s, steps=None, cycle=None):
        if t_s > 7e-3 - 1e-9 and not seen:  # the output at 7 ms, inside the 5-10 ms segment
            seen.append(t_s)
            raise KeyboardInterrupt
        return real(self, t_s, steps, cycle)

    out = tmp_path / "stopped_at_7_ms"
    with monkeypatch.context() as m:
        m.setattr(Heartbeat, "update", update)
        with pytest.raises(KeyboardInterrupt):
            run_study(config, out, progress=False)
    header = _header(out / "checkpoints" / "he_sagittal.npz")
    assert seen == [pytest.approx(7e-3)]
    assert (header["cycles_done"], header["mid_t_s"]) == (0, pytest.approx(7e-3))
    assert run_study(config, out, resume=True, progress=False).complete
    assert _he_rows(out) == _he_rows(ref)
    a = np.load(out / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    np.testing.assert_array_equal(
        a, np.load(ref / "fields" / "cycle_fields.npz")["he_sagittal/cmps"]
    )
    # the history: every output once, the stopped segment's first part from the checkpoint
    hist, want = _rows(out / "histories.csv"), _rows(ref / "histories.csv")
    assert [r["time_s"] for r in hist] == [r["time_s"] for r in want]
    assert hist == want


@pytest.mark.slow
def test_resume_after_sigkill_of_a_real_process(tiny, tmp_path):
    import subprocess
    import sys
    import time

    out = tmp_path / "sigkill"
    code = "import sys; from headimpact.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "run", "tiny", "--out", str(out), "--quiet"]
    )
    ckpt = out / "checkpoints" / "mullins_sagittal.npz"
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert ckpt.exists()
    assert main(["run", "tiny", "--out", str(out), "--resume", "--quiet"]) == 0
    assert _rows(out / "cycles.csv") == _rows(tiny / "cycles.csv")


def test_corrupted_checkpoint_is_refused(tiny, tmp_path):
    out = tmp_path / "corrupt"
    out.mkdir()
    (out / "checkpoints").mkdir()
    src = (tiny / "checkpoints" / "mullins_sagittal.npz").read_bytes()
    (out / "checkpoints" / "mullins_sagittal.npz").write_bytes(src[: len(src) // 2])
    with pytest.raises(CheckpointError, match="corrupted"):
        run_study(load_config("tiny"), out, resume=True, progress=False)


def test_mismatched_checkpoint_is_refused(tiny, tmp_path, capsys):
    out = tmp_path / "mismatch"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "mullins_sagittal.npz").write_bytes(
        (tiny / "checkpoints" / "mullins_sagittal.npz").read_bytes()
    )
    from importlib import resources

    text = (resources.files("headimpact.study") / "data" / "tiny.toml").read_text()
    assert "rest_ms = 6.0" in text
    config = tmp_path / "other.toml"
    config.write_text(text.replace("rest_ms = 6.0", "rest_ms = 7.0"))
    assert main(["run", str(config), "--out", str(out), "--resume", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "does not match" in err and "rest_ms" in err and "Traceback" not in err


def test_instability_keeps_completed_cycles_on_disk_and_in_report(
    tiny, tmp_path, monkeypatch, capsys
):
    from headimpact.errors import InstabilityError
    from headimpact.solver import Solver

    original = Solver.advance

    def advance(self, state, t_end, progress=None, on_output=None):
        if t_end > 0.011:  # second cycle of the tiny study
            raise InstabilityError("the explicit integration diverged (NaN or Inf) at t = 12 ms")
        return original(self, state, t_end, progress, on_output)

    monkeypatch.setattr(Solver, "advance", advance)
    out = tmp_path / "unstable"
    assert main(["run", "tiny", "--out", str(out), "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "diverged" in captured.out and "Traceback" not in captured.err
    rows = _rows(out / "cycles.csv")
    assert [(r["variant"], r["cycle"]) for r in rows] == [("mullins", "1"), ("he", "1")]
    assert rows[0]["cmps95"] == _rows(tiny / "cycles.csv")[0]["cmps95"]
    html = (out / "report.html").read_text()
    assert "incomplete" in html and "diverged" in html
    assert (out / "fields" / "mullins_sagittal_c01.vtu").is_file()


def test_ctrl_c_keeps_completed_cycles_in_the_report_and_resumes(tiny, tmp_path):
    def ctrl_c(run, k):
        raise KeyboardInterrupt

    config = load_config("tiny")
    out = tmp_path / "ctrl_c"
    with pytest.raises(KeyboardInterrupt):
        run_study(config, out, progress=False, on_cycle=ctrl_c)
    assert [(r["variant"], r["cycle"]) for r in _rows(out / "cycles.csv")] == [("mullins", "1")]
    assert "interrupted" in (out / "report.html").read_text()
    assert run_study(config, out, resume=True, progress=False).complete
    assert _rows(out / "cycles.csv") == _rows(tiny / "cycles.csv")


def test_checkpoint_of_another_mesh_is_refused(tiny, tmp_path, monkeypatch):
    # Same config and element count, one element relabelled (as a geometry fix would do):
    # resuming must refuse rather than continue the old mesh's state on the new one.
    from headimpact.study.plan import _head

    out = tmp_path / "remeshed"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "mullins_sagittal.npz").write_bytes(
        (tiny / "checkpoints" / "mullins_sagittal.npz").read_bytes()
    )
    build = _head.build_head_for

    def relabelled(cfg, densities):
        head = build(cfg, densities)
        region = np.array(head.mesh.region)
        soft = np.flatnonzero(region != region[0])
        region[soft[0]] = region[0]
        object.__setattr__(head.mesh, "region", region)
        return head

    monkeypatch.setattr(_head, "build_head_for", relabelled)
    with pytest.raises(CheckpointError, match="mesh_sha256"):
        run_study(load_config("tiny"), out, resume=True, progress=False)


def test_residual_strain_is_the_end_of_rest_mps95_over_the_cycle_peak():
    from headimpact.study.finalise._analysis import residual_strain

    run = RunRecord("he", "sagittal", 2)
    t = np.linspace(0.0, 0.2, 401)[1:]
    pulse = np.exp(-(((t % 0.1) - 0.02) ** 2) / 1e-4)  # peak 1 early in each 0.1 s cycle
    decay = np.where(t <= 0.1, 0.05, 0.3)  # what is left at the end: 5 %, then 30 %
    run.history = {"time_s": t, "mps95": np.maximum(pulse, decay)}
    run.cycles = [
        {"cycle": 1, "t_start_s": 0.0, "t_end_s": 0.1},
        {"cycle": 2, "t_start_s": 0.1, "t_end_s": 0.2},
    ]
    assert residual_strain(run) == pytest.approx(0.3, rel=1e-6)
    run.cycles = run.cycles[:1]
    assert residual_strain(run) == pytest.approx(0.05, rel=1e-6)
    assert residual_strain(RunRecord("he", "sagittal", 2)) is None


def test_tiny_study_reports_the_residual_motion_of_its_short_rests(tiny):
    # The tiny study's 6 ms rests leave the phantom brain ringing: the report says how much.
    summary = json.loads((tiny / "summary.json").read_text())
    ratios = [r["residual_mps95_ratio_max"] for r in summary["runs"]]
    assert all(0.1 < r <= 1.0 for r in ratios)
    html = (tiny / "report.html").read_text()
    assert "Residual motion" in html and "rest_mode" in html


def test_parallel_jobs_give_the_same_results_and_resume_a_sequential_run(tiny, tmp_path):
    # Two worker processes, one core each. One thread may round XLA's small matrix
    # products differently from two (on the 6 mm head CMPS95 drifts ~1 % apart by cycle 5);
    # on the tiny phantom the two modes agree to far better than that.
    out = tmp_path / "jobs"
    assert main(["run", "tiny", "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    _assert_cycles_close(out, tiny)
    a, b = (
        np.load(out / "fields" / "cycle_fields.npz"),
        np.load(tiny / "fields" / "cycle_fields.npz"),
    )
    for key in a.files:
        np.testing.assert_allclose(a[key], b[key], rtol=1e-4, atol=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["provenance"]["jobs"] == 2
    assert {r["threads"] for r in summary["runs"]} == {"one core"}
    killed = tmp_path / "killed-then-jobs"
    with pytest.raises(_Killed):
        run_study(
            load_config("tiny"), killed, progress=False, on_cycle=_kill_after_first_checkpoint
        )
    resumed = run_study(load_config("tiny"), killed, resume=True, progress=False, jobs=2)
    assert resumed.complete
    _assert_cycles_close(killed, tiny)
    # The run begun on all cores and finished on one is flagged; the fresh one is not.
    assert [r.info["threads"] for r in resumed.runs] == ["mixed", "one core"]
    html = (killed / "report.html").read_text()
    assert "resumed with another --jobs mode" in html


def _assert_cycles_close(out, ref):
    rows, want = _rows(out / "cycles.csv"), _rows(ref / "cycles.csv")
    assert [(r["variant"], r["cycle"]) for r in rows] == [(r["variant"], r["cycle"]) for r in want]
    for r, w in zip(rows, want, strict=True):
        assert float(r["cmps95"]) == pytest.approx(float(w["cmps95"]), rel=1e-4)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--jobs", "0"], ["--jobs", ">= 1"]),
        (["--jobs", "2", "--device", "gpu"], ["--jobs 2", "gpu"]),
    ],
)
def test_bad_jobs_give_a_clear_message(tmp_path, capsys, argv, words):
    assert main(["run", "tiny", "--out", str(tmp_path / "o"), "--quiet", *argv]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(w in err for w in words), err


def test_ctrl_c_of_a_parallel_study_keeps_the_cycles_and_resumes(tiny, tmp_path):
    import signal
    import subprocess
    import sys
    import time
    from importlib import resources

    # the tiny study with 4 cycles instead of 2: after the first checkpoint there are
    # still three cycles a run (≈ 1.5 s each) to interrupt, the signal follows within
    # 50 ms (with 2 an idle machine finished the study before the signal arrived)
    text = resources.files("headimpact.study").joinpath("data/tiny.toml").read_text()
    assert "cycles = 2\n" in text
    study = tmp_path / "tiny4.toml"
    study.write_text(text.replace("cycles = 2\n", "cycles = 4\n"))
    out = tmp_path / "jobs-sigint"
    code = "import sys; from headimpact.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "run", str(study), "--out", str(out), "--jobs", "2",
            "--quiet"]  # fmt: skip
    # a child inherits an ignored SIGINT (SIG_IGN survives exec, and Python then installs
    # no KeyboardInterrupt handler): earlier tests in this process can leave it ignored
    # (in the full suite the study then ran to the end and exited 0), a user's shell does
    # not, so start the study as a terminal would
    proc = subprocess.Popen(argv, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    ckpt = out / "checkpoints" / "mullins_sagittal.npz"
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # to the parent only: it stops its workers
    assert proc.wait(timeout=300) == 130
    runs = json.loads((out / "summary.json").read_text())["runs"]
    assert all(r["error"] == "interrupted" for r in runs if r["status"] != "complete")
    assert runs[0]["cycles_done"] >= 1
    # checkpoints written on the local cluster resume in process (and the other way round
    # in test_parallel_jobs_give_the_same_results_and_resume_a_sequential_run)
    assert main(["run", str(study), "--out", str(out), "--resume", "--quiet"]) == 0
    rows, want = _rows(out / "cycles.csv"), _rows(tiny / "cycles.csv")
    assert sorted({int(r["cycle"]) for r in rows}) == [1, 2, 3, 4]
    # the first two of four identical cycles are the tiny study's two
    first = {(r["variant"], r["cycle"]): float(r["cmps95"]) for r in rows if int(r["cycle"]) <= 2}
    assert first == pytest.approx({(w["variant"], w["cycle"]): float(w["cmps95"]) for w in want},
                                  rel=1e-4)  # fmt: skip


def test_voxel_volumes_without_a_solver_match_the_solvers(tiny):
    # Used when an interrupted parallel study has no run that built its solver.
    from headimpact.study.finalise import voxel_volumes
    from headimpact.study.plan._head import build_head_for

    config = load_config("tiny")
    head = build_head_for(config["head"], {})  # the phantom needs no densities
    solver_volumes = np.load(tiny / "fields" / "cycle_fields.npz")["mesh/volume"]
    np.testing.assert_allclose(voxel_volumes(head.mesh), solver_volumes, rtol=1e-9)


def test_force_replaces_a_study_only_once_the_new_one_is_complete(tiny, tmp_path, capsys):
    import shutil

    out = tmp_path / "forced"
    shutil.copytree(tiny, out)
    before = (out / "summary.json").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text('[loading]\ntype = "measured"\nfiles = ["no-such-record.csv"]\n')
    # a bad input fails before anything in --out is touched
    assert main(["run", str(bad), "--out", str(out), "--force", "--quiet"]) == 1
    assert "not found" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == before
    assert not (out / "replaced-study").exists()

    def ctrl_c(run, k):
        raise KeyboardInterrupt

    config = load_config("tiny")
    for _ in range(2):  # interrupted twice: the backup stays the last complete study
        with pytest.raises(KeyboardInterrupt):
            run_study(config, out, force=True, progress=False, on_cycle=ctrl_c)
        assert (out / "replaced-study" / "summary.json").read_text() == before
        summary = json.loads((out / "summary.json").read_text())
        assert not summary["complete"]
        assert any("replaced-study" in w for w in summary["warnings"])
    res = run_study(config, out, force=True, progress=False)
    assert res.complete and not (out / "replaced-study").exists()
    assert _rows(out / "cycles.csv") == _rows(tiny / "cycles.csv")


def test_the_hourglass_ratio_divides_by_what_the_materials_took_of_the_work(tiny):
    # stored + dissipated (viscous, damage), not the stored energy alone: a Prony CSF
    # point sheared far stores more branch energy than the work done and dissipates the
    # difference negatively, which made a resolved head's 28 % hourglass ratio read 0.01 %
    summary = json.loads((tiny / "summary.json").read_text())
    for run, h in zip(summary["runs"], summary["histories"], strict=True):
        took = np.asarray(h["internal"]) + np.asarray(h["viscous_dissipated"]) + np.asarray(
            h["damage_dissipated"])  # fmt: skip
        ok = took > 1e-3 * took.max()
        want = np.max(np.asarray(h["hourglass"])[ok] / took[ok])
        assert run["hourglass_ratio_max"] == pytest.approx(want, rel=1e-9)
    # the tiny Mullins run dissipates: the two divisors differ there
    mullins = summary["histories"][[r["variant"] for r in summary["runs"]].index("mullins")]
    assert np.max(mullins["damage_dissipated"]) > 0.05 * np.max(mullins["internal"])


def test_the_hourglass_guideline_is_for_artificial_stabilisation_only(tiny, tmp_path):
    # C3D8R's hourglass energy is an artefact held to the 5 % guideline; hex8-as's
    # stabilisation energy is the physical bending energy the one-point rule misses.
    c3d8r = json.loads((tiny / "summary.json").read_text())
    assert c3d8r["provenance"]["stabilisation"] == "artificial"
    assert any(w.startswith("Hourglass energy") for w in c3d8r["warnings"])
    assert all("hourglass_ratio_max" in r for r in c3d8r["runs"])
    config = load_config("tiny")
    config["variants"]["names"] = ["he"]
    config["loading"].update(cycles=1, rest_ms=1.0)
    config["solver"].update(element="hex8-as", precision="float32")  # as users run it
    config["output"].update(vtu=False, figures=False, report=False)
    res = run_study(config, tmp_path / "as", progress=False)
    assert res.complete and res.provenance["stabilisation"] == "physical"
    assert not any("Hourglass" in w for w in res.warnings)
    (run,) = res.runs
    assert run.info["stabilisation"] == "physical" and run.info["stabilisation_ratio_max"] > 0
    assert "hourglass_ratio_max" not in run.info
    # the same divisor in float32, the production precision: stored + dissipated
    h = run.history
    took = np.asarray(h["internal"], float) + np.asarray(h["viscous_dissipated"]) + np.asarray(
        h["damage_dissipated"])  # fmt: skip
    ok = took > 1e-3 * took.max()
    want = np.max(np.asarray(h["hourglass"])[ok] / took[ok])
    assert run.info["stabilisation_ratio_max"] == pytest.approx(want, rel=1e-9)
