"""The stage config: one TOML, defaults, presets, and errors that name the key."""

import dataclasses
import json

import pytest
from helpers.cli import ROOT

from demoreel.pipeline.config import (
    COMMAND_LINE,
    DEFAULTS,
    LABEL,
    RECORDED,
    CleanConfig,
    ConfigRequest,
    PipelineConfig,
    PlanQuery,
    config_from_dict,
    config_of_provenance,
    config_toml,
    key_ranges,
    load_config,
    preset_names,
    resolve_config,
)
from demoreel.schemas.errors import InputError


def test_defaults_are_the_documented_ones():
    c = load_config().clean
    assert c == CleanConfig()
    assert (c.window_s, c.cosine_max, c.origin, c.offsets, c.gaussian_sigma) == (
        0.5,
        0.95,
        "frame",
        (0.0, 0.0, 0.0),
        1.0,
    )
    assert (c.reject_not_tracked, c.reject_inferred, c.histogram_bins) == (False, False, 20)


def test_presets_for_both_demonstrations_load_and_a_file_overrides_them(tmp_path):
    assert {"pick-place", "pour"} <= set(preset_names())
    for name in ("pick-place", "pour"):
        assert load_config(preset=name).clean.reject_inferred is True
    f = tmp_path / "c.toml"
    f.write_text('preset = "pour"\n[clean]\ngaussian_sigma = 0\norigin = "median"\n')
    c = load_config(f).clean
    assert c.gaussian_sigma == 0.0 and c.origin == "median" and c.offsets == load_config(preset="pour").clean.offsets


def test_config_json_and_sha_change_with_any_key():
    a, b = PipelineConfig(), config_from_dict({"clean": {"cosine_max": 0.9}})
    assert a.sha256() != b.sha256() and a.to_json() == PipelineConfig().to_json()
    assert '"cosine_max":0.9' in b.to_json()


@pytest.mark.parametrize(
    "text, key",
    [
        ("[clean]\nwindow = 0.5\n", "clean.window"),
        ('[clean]\nwindow_s = "half"\n', "clean.window_s"),
        ("[clean]\noffsets = [0, 0]\n", "clean.offsets"),
        ('[clean]\noffsets = [0, "a", 0]\n', "clean.offsets[1]"),
        ('[clean]\norigin = "hips"\n', "clean.origin"),
        ("[clean]\nreject_not_tracked = 1\n", "clean.reject_not_tracked"),
        ("[clean]\nwindow_s = -1.0\n", "clean.window_s"),
        ("[cleaning]\n", "cleaning"),
        ('preset = "juggle"\n', "preset"),
    ],
)
def test_bad_keys_are_input_errors_naming_the_key(tmp_path, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        load_config(f)
    assert err.value.where == key and err.value.path == str(f)


@pytest.mark.slow
def test_cli_reports_config_errors_on_one_line_with_exit_2(tmp_path, cli):
    f = tmp_path / "bad.toml"
    f.write_text("[clean]\ncosine = 0.9\n")
    take = tmp_path / "t.mcap"  # never opened: the config is checked first
    for args, key in (([take, "--config", f], "clean.cosine"), ([take, "--preset", "juggle"], "preset")):
        proc = cli("process", *args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("demoreel: ") and f":{key}: " in line
    f.write_text("[clean\n")
    proc = cli("process", take, "--config", f)
    assert proc.returncode == 2 and "invalid TOML" in proc.stderr


def _documented_rows(section: str) -> dict[str, list[str]]:
    """Rows of the configuration reference's table whose header starts ``| `[SECTION]` key``:
    key -> cells."""
    text = (ROOT / "docs" / "configuration.md").read_text().split("\n")
    start = next(i for i, line in enumerate(text) if line.startswith(f"| `{section}` key"))
    rows = {}
    for line in text[start + 2 :]:
        if not line.startswith("| `"):
            break
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        rows[cells[0].strip("`")] = cells
    return rows


@pytest.mark.parametrize(
    "section, cls",
    [(f"[{f.name}]", type(getattr(PipelineConfig(), f.name))) for f in dataclasses.fields(PipelineConfig)]
    + [("[[dmp.plan]]", PlanQuery)],
)
def test_the_configuration_tables_list_every_key_with_its_default_and_range(section, cls):
    rows, ranges = _documented_rows(section), key_ranges(cls)
    assert set(rows) == {f.name for f in dataclasses.fields(cls)}
    for f in dataclasses.fields(cls):
        if f.default is dataclasses.MISSING:  # a required key: no default
            assert rows[f.name][1] == "required", f.name
        else:
            default = json.loads(json.dumps(f.default))  # tuples as lists
            assert json.loads(rows[f.name][1].strip("`")) == default, f.name
        assert rows[f.name][2] == ranges.get(f.name, "—"), f.name


def test_plan_queries_come_from_an_array_of_tables_and_are_checked(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(
        '[dmp]\nd_gain = 10\n[[dmp.plan]]\nname = "up"\ngoal_offset_m = [0, 0, 0.1]\n'
        '[[dmp.plan]]\nname = "turn"\ngoal_rotate_axis = "o"\ngoal_rotate_deg = -30\nmode = "cartesian"\n'
    )
    c = load_config(f).dmp
    assert c.d_gain == 10.0 and c.k_gain == 100.0 and c.basis_functions == 0
    assert c.plan == (
        PlanQuery("up", goal_offset_m=(0.0, 0.0, 0.1)),
        PlanQuery("turn", goal_rotate_axis="o", goal_rotate_deg=-30.0, mode="cartesian"),
    )
    assert load_config().dmp.d_gain == "critical" and load_config().dmp.plan == ()
    for preset, basis in (("pick-place", 7), ("pour", 13)):
        d = load_config(preset=preset).dmp
        assert d.basis_functions == basis and len(d.plan) >= 2 and d.d_gain == "critical"
    for text, key, what in (
        ('[[dmp.plan]]\nname = "a"\n[[dmp.plan]]\nname = "a"\n', "dmp.plan[1].name", "listed twice"),
        ('[[dmp.plan]]\nname = "reproduce"\n', "dmp.plan[0].name", "always planned"),
        ('[[dmp.plan]]\nname = "a b"\n', "dmp.plan[0].name", "letters, digits"),
        ("[[dmp.plan]]\ngoal_offset_m = [0, 0, 0]\n", "dmp.plan[0].name", "is required"),
        ('[[dmp.plan]]\nname = "a"\ngoal_rotate_axis = "x"\n', "dmp.plan[0].goal_rotate_axis", "one of"),
        ('[[dmp.plan]]\nname = "a"\ngoal_offset_m = [0, 7, 0]\n', "dmp.plan[0].goal_offset_m[1]", "[-5, 5]"),
        ('[dmp]\nd_gain = "strong"\n', "dmp.d_gain", "a number or one of 'critical'"),
        ("[dmp]\nd_gain = 5000\n", "dmp.d_gain", "must be in [0, 1000]"),
        ("[dmp]\nplan = 3\n", "dmp.plan", "must be an array"),
    ):
        f.write_text(text)
        with pytest.raises(InputError) as err:
            load_config(f)
        assert err.value.where.startswith(key) and what in err.value.what, (text, err.value)


@pytest.mark.parametrize(
    "text, key, what",
    [
        ("[clean]\nwindow_s = 1e-9\n", "clean.window_s", "must be in [0.05, 60]"),
        ("[clean]\ngaussian_sigma = 1e9\n", "clean.gaussian_sigma", "must be in [0, 100]"),
        ("[clean]\nhistogram_bins = 100000000\n", "clean.histogram_bins", "must be in [1, 1000]"),
        ("[clean]\nwindow_s = inf\n", "clean.window_s", "finite"),
        ("[clean]\noffsets = [0, nan, 0]\n", "clean.offsets[1]", "finite"),
        ("[ik]\nseed = 5000000000\n", "ik.seed", "must be in [0, 4294967295]"),
        ("[ik]\nseed = -1\n", "ik.seed", "must be in"),
    ],
)
def test_numbers_out_of_their_range_or_not_finite_are_refused(tmp_path, text, key, what):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        load_config(f)
    assert err.value.where == key and what in err.value.what


def test_a_retired_key_is_refused_in_a_toml_and_dropped_from_a_provenance(tmp_path):
    f = tmp_path / "old.toml"
    f.write_text("[ik]\ntorch_threads = 2\n")
    with pytest.raises(InputError) as err:
        load_config(f)
    assert err.value.where == "ik.torch_threads" and "no longer a key" in err.value.what and "numpy" in err.value.what
    # a derived file made by an earlier version recorded it: its config still reads
    old = json.loads(PipelineConfig().to_json())
    old["ik"]["torch_threads"] = 1
    assert config_of_provenance(old, "provenance") == PipelineConfig()


def test_the_config_file_must_be_a_utf8_text_file(tmp_path):
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf[clean]\ncosine_max = 0.9\n")
    assert load_config(bom).clean.cosine_max == 0.9
    with pytest.raises(InputError, match="is a directory"):
        load_config(tmp_path)
    binary = tmp_path / "take.toml"
    binary.write_bytes(b"\x89MCAP0\r\n\x01\x00")
    with pytest.raises(InputError, match="not UTF-8"):
        load_config(binary)


def test_a_configs_digest_is_kept_and_follows_its_fields():
    import hashlib
    import pickle

    config = load_config(preset="pick-place")
    digest = config.sha256()
    assert digest == config.sha256() == hashlib.sha256(config.to_json().encode()).hexdigest()
    other = dataclasses.replace(config, ik=dataclasses.replace(config.ik, tracks=config.ik.tracks - 1))
    assert other.sha256() != digest and other != config
    assert pickle.loads(pickle.dumps(config)) == config and dataclasses.asdict(config) == dataclasses.asdict(other) | {
        "ik": dataclasses.asdict(config.ik)
    }


# ------------------------------------------------------------------ the config a take gets


def test_a_files_plans_add_to_the_presets_and_one_of_the_same_name_replaces_it(tmp_path):
    preset = [q.name for q in load_config(preset="pour").dmp.plan]
    f = tmp_path / "c.toml"
    f.write_text(
        'preset = "pour"\n[[dmp.plan]]\nname = "goal-left"\ngoal_offset_m = [0, 0.2, 0]\n'
        '[[dmp.plan]]\nname = "end-left-down"\ngoal_offset_m = [0, 0.1, -0.1]\nmode = "cartesian"\n'
    )
    plans = load_config(f).dmp.plan
    assert [q.name for q in plans] == [*preset, "goal-left"]  # in the preset's order, the new one last
    replaced = plans[preset.index("end-left-down")]
    assert replaced.goal_offset_m == (0.0, 0.1, -0.1) and replaced.mode == "cartesian"
    sources = resolve_config(ConfigRequest.of(f)).sources
    assert sources["dmp.plan.end-left-down"] == sources["dmp.plan.goal-left"] == f"file {f}"
    assert sources["dmp.plan.end-turn-45"] == "preset pour"
    f.write_text('preset = "pour"\n[[dmp.plan]]\nname = "a"\n[[dmp.plan]]\nname = "a"\n')
    with pytest.raises(InputError, match="listed twice"):  # a name twice in one file is still an error
        load_config(f)


def test_set_overrides_are_toml_values_checked_by_the_same_bounds():
    c = ConfigRequest.of(preset="pour", overrides=["clean.offsets=[0.3,-0.45,0]", "clean.origin=median"])
    r = resolve_config(c)
    assert r.config.clean.offsets == (0.3, -0.45, 0.0) and r.config.clean.origin == "median"
    assert r.config.clean.reject_inferred is True and r.source("clean.offsets") == "--set"
    assert r.source("clean.reject_inferred") == "preset pour" and r.source("ik.tip") == "default"
    plans = ConfigRequest.of(overrides=['dmp.plan=[{name="up", goal_offset_m=[0, 0, 0.1]}]'])
    assert [q.name for q in plans.base_config().dmp.plan] == [] and resolve_config(plans).config.dmp.plan[
        0
    ].name == "up"
    for text, key, what in (
        ("clean.window_s=1e-9", "clean.window_s", "must be in [0.05, 60]"),
        ("clean.offsets=[0, 9, 0]", "clean.offsets[1]", "must be in [-5, 5]"),
        ("clean.window=0.5", "clean.window", "unknown key"),
        ("ik.tip=[1,", "ik.tip", "not a TOML value"),
        ("offsets", "offsets", "must be SECTION.KEY=VALUE"),
        ("clean=1", "clean=1", "must be SECTION.KEY=VALUE"),
    ):
        with pytest.raises(InputError) as err:
            ConfigRequest.of(overrides=[text])
        assert err.value.path == "--set" and err.value.where == key and what in err.value.what, (text, err.value)


def test_a_takes_config_is_the_command_lines_else_recorded_else_its_labels_preset_else_the_defaults():
    recorded = json.loads(load_config(preset="pick-place").to_json())
    nothing, given = ConfigRequest.of(), ConfigRequest.of(preset="pour")
    r = resolve_config(given, recorded=recorded, recorded_in="t.derived.mcap", label="pick-place")
    assert r.kind == COMMAND_LINE and r.config == load_config(preset="pour") and "preset pour" in r.origin
    r = resolve_config(nothing, recorded=recorded, recorded_in="t.derived.mcap", label="pour")
    assert r.kind == RECORDED and r.config.clean == load_config(preset="pick-place").clean
    assert r.origin == "recorded in t.derived.mcap" and r.source("clean.offsets") == "recorded in t.derived.mcap"
    r = resolve_config(nothing, label="pour")
    assert r.kind == LABEL and r.config == load_config(preset="pour") and r.origin == "preset pour (the take's label)"
    r = resolve_config(nothing, label="juggling")
    assert r.kind == DEFAULTS and r.config == PipelineConfig()
    # the overrides go on top of whichever it is
    r = resolve_config(ConfigRequest.of(overrides=["clean.window_s=0.6"]), recorded=recorded, recorded_in="t.d")
    assert r.kind == RECORDED and r.config.clean.window_s == 0.6 and r.config.clean.offsets == (0.35, -0.1, -0.25)
    assert r.origin == "recorded in t.d, with --set clean.window_s"
    # a recorded config another version wrote (an unknown key) is passed over, and said so
    old = {**recorded, "clean": {**recorded["clean"], "windowing": 1}}
    r = resolve_config(nothing, recorded=old, recorded_in="t.d", label="pick-place")
    assert r.kind == LABEL and "the config recorded in t.d does not load" in r.origin


def test_the_config_as_toml_reads_back_as_the_same_config_each_value_with_its_source(tmp_path):
    request = ConfigRequest.of(preset="pour", overrides=["clean.offsets=[0.3,-0.45,0]", "dmp.d_gain=10"])
    r = resolve_config(request)
    text = config_toml(r, "the config")
    f = tmp_path / "shown.toml"
    f.write_text(text)
    assert load_config(f) == r.config  # a user can start a file of their own from it
    lines = {line.split("=")[0].strip(): line for line in text.splitlines() if "=" in line and "#" in line}
    assert lines["offsets"].endswith("# --set") and lines["reject_inferred"].endswith("# preset pour")
    assert lines["tip"].endswith("# default") and lines["d_gain"].startswith("d_gain = 10.0")
    assert text.count("[[dmp.plan]]") == len(load_config(preset="pour").dmp.plan)
    assert set(r.every_source()) >= {"clean.offsets", "report.max_points", "dmp.plan.end-turn-45"}


def test_presets_have_a_one_line_description():
    from demoreel.pipeline.config import preset_descriptions

    described = preset_descriptions()
    assert set(described) == set(preset_names()) and all(d and "\n" not in d for d in described.values())
    assert "pick and place" in described["pick-place"] and "pour" in described["pour"]
