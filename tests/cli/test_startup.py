"""Start-up: what a command imports before its work needs it, and ``demoreel --help``.

Assertions on which modules a command imports, never on its time (the machine is shared):
``--help`` of every command imports nothing but click and demoreel's own command modules,
and the commands a person waits for import only what their work needs."""

import json
import subprocess
import sys

import pytest

from demoreel.cli import COMMANDS

# What costs a command a second or more to import, and what needs it.
HEAVY = ("torch", "pytorch_kinematics", "matplotlib", "rerun", "scipy", "pandas", "pyarrow", "dask", "distributed")

_IMPORTED = (
    "import json, sys\n"
    "from demoreel.cli import main\n"
    "status = main(sys.argv[2:])\n"
    "json.dump({'status': status, 'modules': sorted(sys.modules)}, open(sys.argv[1], 'w'))\n"
)


def imported(tmp_path, *args) -> set[str]:
    """The modules ``demoreel ARGS`` has imported when it returns (a fresh interpreter)."""
    out = tmp_path / "modules.json"
    proc = subprocess.run(
        [sys.executable, "-c", _IMPORTED, out, *map(str, args)], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["status"] == 0, proc.stderr
    return set(doc["modules"])


def heavy(modules: set[str]) -> set[str]:
    return {m for m in HEAVY if m in {name.split(".")[0] for name in modules}}


def test_each_commands_one_line_help_is_where_its_docstring_starts():
    import importlib

    for name, entry in COMMANDS.items():
        module, _, attr = entry.target.partition(":")
        command = getattr(importlib.import_module(module), attr)
        assert entry.help == command.get_short_help_str(limit=1000), name


def test_the_batch_default_reprocess_help_states_is_the_archives():
    from demoreel.cli.options import ARCHIVE_BATCH
    from demoreel.pipeline.archive import DEFAULT_BATCH

    assert ARCHIVE_BATCH == DEFAULT_BATCH


def test_the_command_list_imports_no_command(tmp_path):
    modules = imported(tmp_path, "--help")
    assert "demoreel.cli" in modules and not {m for m in modules if m.startswith("demoreel.cli.")}
    assert "numpy" not in modules and not heavy(modules)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_commands_help_imports_only_click_and_the_command(tmp_path, name):
    modules = imported(tmp_path, name, "--help")
    assert COMMANDS[name].target.partition(":")[0] in modules
    assert "numpy" not in modules and not heavy(modules), sorted(heavy(modules))


@pytest.fixture(scope="module")
def work(tmp_path_factory, processed):
    """A processed take (every stage) and an up-to-date archive of it, in a folder of their own."""
    folder = tmp_path_factory.mktemp("startup")
    take, derived = processed
    (folder / take.name).write_bytes(take.read_bytes())
    (folder / derived.name).write_bytes(derived.read_bytes())
    archive = folder / "archive"
    archive.mkdir()
    (archive / take.name).write_bytes(take.read_bytes())
    return folder


def test_plan_imports_nothing_heavy(tmp_path, work):
    modules = imported(tmp_path, "plan", work / "pick.derived.mcap", "--name", "g1", "--goal-offset", "0,0.05,0")
    assert not heavy(modules), sorted(heavy(modules))
    assert "demoreel.pipeline.ik.pool" in modules  # it did solve


def test_process_imports_scipy_for_the_cleaning_alone(tmp_path, work):
    modules = imported(tmp_path, "process", work / "pick.mcap", "--preset", "pick-place", "--force")
    assert heavy(modules) == {"scipy"}
    assert not {m for m in modules if m.startswith(("scipy.spatial", "scipy.linalg", "scipy.interpolate"))}


def test_report_of_a_take_imports_scipy_for_the_cleaning_verdicts_alone(tmp_path, work):
    modules = imported(tmp_path, "report", work / "pick.mcap", "-o", tmp_path / "r.html")
    assert heavy(modules) <= {"scipy"}, sorted(heavy(modules))


def test_reprocess_with_nothing_to_do_imports_no_cluster_and_no_scipy(tmp_path, work):
    args = ("reprocess", work / "archive", "--preset", "pick-place", "--workers", "1")
    imported(tmp_path, *args)  # processes the take
    modules = imported(tmp_path, *args)  # then nothing changed
    assert heavy(modules) <= {"pyarrow", "pandas"}, sorted(heavy(modules))
