import subprocess
import sys

from slapsig import datasets
from slapsig.cli import main


def test_help_lists_commands(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "COMMAND" in out


def test_datasets_accessor_finds_engines():
    assert (datasets.path("engines")).is_dir()


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "slapsig", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("slapsig ")


def test_closed_stdout_is_not_an_error():
    # `slapsig info | head -1`: the reader leaves early; no traceback, exit 0
    cmd = f"'{sys.executable}' -m slapsig info | head -1"
    r = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd}"], capture_output=True, text=True)
    assert r.stdout.startswith("file:")
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr


def test_help_still_prints_usage(capsys):
    import pytest

    with pytest.raises(SystemExit) as e:
        main(["analyse", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: slapsig analyse") and "--overwrite" in out


def _one_line_error(capsys, argv):
    import pytest

    with pytest.raises(SystemExit) as e:
        main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert e.value.code == 2 and len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert "usage:" not in captured.err
    return lines[0]


def test_argument_errors_are_one_line_and_exit_2(capsys):
    line = _one_line_error(capsys, ["info", "--no-such-option"])
    assert "unrecognized arguments: --no-such-option" in line and "--help" in line
    assert "required" in _one_line_error(capsys, [])
    assert "invalid choice" in _one_line_error(capsys, ["no-such-command"])
    assert "--band" in _one_line_error(capsys, ["analyse", "--band", "450"])
