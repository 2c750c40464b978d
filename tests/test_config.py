"""The stage config: one TOML, defaults, presets, and errors that name the key."""

import pytest

from demoreel.pipeline.config import CleanConfig, PipelineConfig, config_from_dict, load_config, preset_names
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
