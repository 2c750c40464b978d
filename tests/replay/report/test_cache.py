"""A derived file's experiments, kept between reports: the same report, read back, not planned again."""

import json

import pytest

from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.dmp import experiments as planning
from demoreel.pipeline.dmp.stage import derived_config
from demoreel.replay.report import cache


@pytest.fixture
def own_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("DEMOREEL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "experiments"


def test_experiments_are_planned_once_and_read_back_alike(processed, own_folder, monkeypatch):
    _, derived_path = processed
    d = read_derived(derived_path)
    first = cache.experiments_of(d, derived_config(d))
    (kept,) = own_folder.glob("*.json")
    assert kept == cache.cache_path(derived_path)

    def planned(*args):
        raise AssertionError("planned again")

    monkeypatch.setattr(cache, "run_experiments", planned)
    again = cache.experiments_of(d, derived_config(d))
    assert json.dumps(again.to_json()) == json.dumps(first.to_json())  # every field, NaN as null
    assert again.experiments[0].joint.status == first.experiments[0].joint.status


def test_a_cache_file_that_is_no_report_is_planned_again_and_replaced(processed, own_folder):
    _, derived_path = processed
    d = read_derived(derived_path)
    path = cache.cache_path(derived_path)
    path.parent.mkdir(parents=True)
    for junk in ('{"label": 3}', "[1, 2", "null", '{"rho_demo": NaN}'):
        path.write_text(junk)
        rep = cache.experiments_of(d, derived_config(d))
        assert cache.ExperimentsReport.from_json(json.loads(path.read_text())).label == rep.label


def test_another_derived_file_or_code_is_another_entry(processed, tmp_path, own_folder, monkeypatch):
    _, derived_path = processed
    copy = tmp_path / "copy.derived.mcap"
    copy.write_bytes(derived_path.read_bytes())
    assert cache.cache_path(copy) == cache.cache_path(derived_path)  # the bytes, not the name
    copy.write_bytes(derived_path.read_bytes() + b"\0")
    assert cache.cache_path(copy) != cache.cache_path(derived_path)
    monkeypatch.setattr(cache, "code_version", lambda: "another")
    assert cache.cache_path(derived_path).name != cache.cache_path(copy).name


def test_the_cache_keeps_the_most_recently_used(processed, own_folder, monkeypatch):
    _, derived_path = processed
    d = read_derived(derived_path)
    rep = planning.run_experiments(d, derived_config(d))
    monkeypatch.setattr(cache, "KEEP", 3)
    own_folder.mkdir(parents=True)
    for i in range(5):
        cache._write(own_folder / f"{i:040d}.json", rep)
    assert len(list(own_folder.glob("*.json"))) == 3
