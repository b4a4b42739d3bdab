"""Study configuration: built-in studies load; bad configs give clear messages."""

import tomllib

import pytest

from headimpact.cli import main
from headimpact.errors import ConfigError
from headimpact.study import (
    apply_overrides,
    builtin_studies,
    config_text,
    load_config,
    validate_config,
)


def test_builtin_studies_load_and_resolve():
    names = builtin_studies()
    for required in ("demo", "paper-single-axis", "paper-multiaxial", "validation", "tiny"):
        assert required in names
    single = load_config("paper-single-axis")
    assert single["loading"]["axes"] == ["coronal", "sagittal", "axial"]
    assert single["loading"]["cycles"] == 5
    assert single["loading"]["rest_ms"] == 200.0
    assert single["loading"]["peak_rad_s"] == [15.0, 36.0, 19.8]
    multi = load_config("paper-multiaxial")
    assert multi["loading"]["cycles"] == 20 and multi["variants"]["names"] == [
        "mullins",
        "he",
        "lvhe",
    ]
    # defaults are filled in
    assert load_config("demo")["solver"]["hourglass"] == -1.0
    assert load_config("demo")["maps"]["csdm_threshold"] == 0.15


def test_resolved_config_round_trips(tmp_path):
    config = load_config("demo")
    text = config_text(config, {"version": "1.0", "git_revision": None})
    path = tmp_path / "resolved.toml"
    path.write_text(text)
    assert tomllib.loads(text)["provenance"] == {"version": "1.0"}
    assert load_config(path) == config


def test_overrides():
    config = apply_overrides(load_config("demo"), resolution=4, device=None, precision="float64")
    assert config["head"]["resolution_mm"] == 4.0
    assert config["solver"]["precision"] == "float64"
    with pytest.raises(ConfigError, match="--resolution"):
        apply_overrides(config, resolution=0.1)
    with pytest.raises(ConfigError, match="precision"):
        apply_overrides(config, precision="float16")


def test_relative_paths_resolved_against_config(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[loading]\ntype = "measured"\nfiles = ["imp1.csv"]\n')
    config = load_config(path)
    assert config["loading"]["files"] == [str(tmp_path / "imp1.csv")]


# (TOML text, words the message must contain)
BAD = [
    ("[heads]\nsource = 'builtin'", ["section", "heads", "head"]),
    ("[head]\nresolushun_mm = 4", ["head.resolushun_mm", "resolution_mm"]),
    ("[head]\nresolution_mm = 0", ["head.resolution_mm", "0", ">= 0.5"]),
    ("[head]\nresolution_mm = 12.0", ["head.resolution_mm", "<= 10"]),
    ("[head]\nresolution_mm = 'four'", ["head.resolution_mm", "'four'", "a number"]),
    ("[head]\nsource = 'mri'", ["head.source", "'mri'", "'builtin'"]),
    ("[head]\nsource = 'segmentation'", ["head.segmentation", "label-volume"]),
    ("[variants]\nnames = []", ["variants.names", "non-empty"]),
    ("[variants]\nnames = ['mullins', 'elastic']", ["variants.names", "'elastic'", "lvhe"]),
    ("[variants]\nnames = ['he', 'he']", ["variants.names", "at most once"]),
    ("[variants]\nnames = 'he'", ["variants.names", "list of strings"]),
    (
        "[variants.custom.soft]\ngray_matter = 'brain-he'",
        ["variants.custom.soft.gray_matter", "grey_matter"],
    ),
    ("[variants.custom.soft]\nbase = 'rubber'", ["variants.custom.soft.base", "mullins"]),
    ("[loading]\ntype = 'random'", ["loading.type", "'random'", "multiaxial"]),
    ("[loading]\naxes = ['sagittal', 'lateral']", ["loading.axes", "'lateral'", "coronal"]),
    ("[loading]\ncycles = 0", ["loading.cycles", "0", ">= 1"]),
    ("[loading]\ncycles = 2.5", ["loading.cycles", "2.5", "an integer"]),
    ("[loading]\npulse_ms = 0", ["loading.pulse_ms", "> 0"]),
    ("[loading]\nrest_ms = -5", ["loading.rest_ms", "-5", ">= 0"]),
    ("[loading]\nrest_mode = 'paused'", ["loading.rest_mode", "'paused'", "'settled'"]),
    ("[loading]\npeak_rad_s = [36.0]", ["loading.peak_rad_s", "three numbers"]),
    ("[loading]\ntype = 'measured'", ["loading.files", "at least one CSV"]),
    ("[loading]\ntime_unit = 'min'", ["loading.time_unit", "'min'", "'ms'"]),
    ("[solver]\nprecision = 'float16'", ["solver.precision", "float16", "float64"]),
    ("[solver]\ndevice = 'tpu'", ["solver.device", "'tpu'", "'gpu'"]),
    ("[solver]\noutput_interval_ms = -1", ["solver.output_interval_ms", "> 0"]),
    ("[solver]\nsafety = 1.5", ["solver.safety", "1.5", "<= 1"]),
    ("[solver]\nmaxima_interval_ms = -0.1", ["solver.maxima_interval_ms", ">= 0"]),
    ("[output]\nfields = ['cmps', 'stress']", ["output.fields", "'stress'", "'damage'"]),
    ("[output]\nvtu = 'yes'", ["output.vtu", "true or false"]),
    ("[risk]\nubric_preset = 'brain'", ["risk.ubric_preset", "'mps'"]),
    ("[risk.override.mps95_ais2]\na2 = -1.0", ["risk.override.mps95_ais2.a2", "> 0"]),
    ("[risk.override.mps95_ais2]\nlambda = 3.0", ["risk.override.mps95_ais2.lambda", "a1"]),
    ("[risk]\ncmps95_curve = 'nope'", ["risk.cmps95_curve", "'nope'", "mps95_ais2"]),
    ("study = 3", ["[study]", "table"]),
    ("[head\nsource = 'builtin'", ["not valid TOML"]),
]


@pytest.mark.parametrize(
    ("text", "words"), BAD, ids=[b[0].split("\n")[0] + b[0][-12:] for b in BAD]
)
def test_bad_config_gives_clear_message(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, (word, message)


def test_at_least_fifteen_distinct_bad_configs():
    assert len({text for text, _ in BAD}) >= 15


def test_bad_config_through_cli_is_a_message_not_a_traceback(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[loading]\ncycles = -3\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "loading.cycles" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_unknown_study_name(tmp_path, capsys):
    assert main(["run", "no-such-study", "--out", str(tmp_path / "o")]) == 1
    assert "built-in studies" in capsys.readouterr().err


def test_validate_config_rejects_non_table():
    with pytest.raises(ConfigError):
        validate_config([], "x")  # type: ignore[arg-type]


def test_head_densities_are_the_variants_and_must_agree(tmp_path):
    from headimpact.materials import head_variant, region_densities
    from headimpact.study.plan import head_densities, study_variants

    def densities(config):
        return head_densities(config, study_variants(config))

    assert densities(load_config("demo")) == region_densities(head_variant("mullins"))
    assert densities(load_config("tiny")) == {}  # the phantom is centred on its sphere
    path = tmp_path / "s.toml"
    path.write_text(
        '[variants]\nnames = ["he", "dense"]\n[variants.custom.dense]\nbase = "he"\n'
        'brain_bulk = "dense-brain"\n[materials.dense-brain]\nmodel = "neo-hooke"\n'
        'source = "test"\ndensity = { value = 1200.0, unit = "kg/m^3" }\n'
        'mu = { value = 6.44, unit = "kPa" }\nbulk = { value = 1.46, unit = "GPa" }\n'
    )
    with pytest.raises(ConfigError) as info:
        densities(load_config(path))
    for word in ("'he'", "'dense'", "'grey_matter'", "1130", "1200", "separate studies"):
        assert word in str(info.value), (word, str(info.value))


@pytest.mark.parametrize(
    ("section", "key", "value", "suggestion"),
    [
        ("loading", "angular_velocity_unit", "deg/s", "loading.omega_unit"),  # the Python name
        ("loading", "time_units", "ms", "loading.time_unit"),  # a misspelling
        ("solver", "kappa", 0.05, "solver.hourglass"),
        ("solver", "wave_speed_cap", -1, "solver.wave_speed_cap_m_s"),
    ],
)
def test_a_key_known_under_another_name_gets_did_you_mean(section, key, value, suggestion):
    with pytest.raises(ConfigError) as info:
        validate_config({section: {key: value}}, "my.toml")
    message = str(info.value)
    assert f"Did you mean {suggestion}?" in message and f"{section}.{key}" in message


def test_an_unknown_key_with_no_near_name_says_check_the_spelling():
    with pytest.raises(ConfigError, match="check the spelling") as info:
        validate_config({"solver": {"zzz": 1}}, "my.toml")
    assert "Did you mean" not in str(info.value)


def test_hourglass_with_an_element_that_has_none_is_refused_at_planning():
    from headimpact.study.plan import solver_options

    config = load_config("tiny")
    config["solver"].update(element="hex8-as", hourglass=0.05)
    with pytest.raises(ConfigError, match="only the c3d8r element") as info:
        solver_options(config["solver"])
    assert "solver.hourglass" in str(info.value) and "'hex8-as'" in str(info.value)
    config["solver"].update(element="c3d8r")
    options = solver_options(config["solver"])
    assert options.element.hourglass == 0.05 and options.wave_speed_cap is None
    config["solver"].update(wave_speed_cap_m_s=-1.0, hourglass=-1.0, safety=0.0)
    options = solver_options(config["solver"])
    assert options.wave_speed_cap == "auto" and options.safety is None
    assert options.element.hourglass == type(options.element)().hourglass  # the default κ


def test_maxima_interval_reaches_the_solver_in_seconds():
    from headimpact.study.plan import solver_options

    config = load_config("tiny")
    assert config["solver"]["maxima_interval_ms"] == 0.0  # every step, the default
    assert solver_options(config["solver"]).solver_kwargs()["maxima_interval"] == 0.0
    config["solver"]["maxima_interval_ms"] = 5.0
    assert solver_options(config["solver"]).solver_kwargs()["maxima_interval"] == 5e-3


def test_the_anatomical_default_keeps_voxel_checkpoints_and_refuses_extruded_ones():
    """csf_layer_thickness became "anatomical": a voxel-CSF study (rows 0, where the key
    changes nothing) hashes as before, so its checkpoints resume; a resolved one written
    with the old default (extruded) is a different mesh and is refused on that key."""
    import copy

    from headimpact.study.plan import physics_config

    new = load_config("tiny")
    assert new["head"]["csf_layer_thickness"] == "anatomical"
    old = copy.deepcopy(new)
    old["head"]["csf_layer_thickness"] = "extruded"  # what the old default resolved to
    assert new["head"]["csf_layer_rows"] == 0
    assert physics_config(new) == physics_config(old)
    for c in (new, old):
        c["head"]["csf_layer_rows"] = 4
    assert physics_config(new) != physics_config(old)
    assert physics_config(new)["head"]["csf_layer_thickness"] == "anatomical"
    assert "csf_layer_thickness" not in physics_config(old)["head"]


def test_the_layer_shape_keeps_old_checkpoints_and_names_the_mesh():
    """[head] csf_layer_shape came after checkpoints existed: at its default ("offset") it
    hashes as before; "faired" is another mesh, and mesh_kind (the error table's and
    benchmarks/convergence.py's name) says so, in the order the table uses."""
    import copy

    from headimpact.study.plan import mesh_kind, physics_config

    config = load_config("tiny")
    assert config["head"]["csf_layer_shape"] == "offset"
    old = copy.deepcopy(config)
    del old["head"]["csf_layer_shape"]
    assert physics_config(config) == physics_config(old)
    assert mesh_kind(config["head"]) == "voxels"
    config["head"].update(csf_layer_rows=4, csf_layer_shape="faired", smooth_interfaces=True)
    faired = physics_config(config)
    assert faired["head"]["csf_layer_shape"] == "faired"
    assert faired != physics_config({**config, "head": {**config["head"], "csf_layer_shape":
                                                        "offset"}})  # fmt: skip
    assert mesh_kind(config["head"]) == "resolved-anatomical-faired-smooth"
    config["head"]["csf_layer_rows"] = 0  # no resolved layer: the shape says nothing
    assert mesh_kind(config["head"]) == "voxels-smooth"


def test_a_faired_layer_without_rows_is_refused_at_planning(tmp_path):
    """csf_layer_shape = "faired" shapes a resolved layer; with csf_layer_rows = 0 there is
    none, and the plan says so (and how to fix it) before any head is built."""
    from headimpact.study.plan import plan_study

    config = load_config("paper-single-axis")
    config["head"].update(csf_layer_shape="faired", csf_layer_rows=0)
    with pytest.raises(ConfigError, match="csf_layer_shape.*csf_layer_rows = N > 0"):
        plan_study(config, tmp_path, resume=False, threads="auto", device="cpu")
