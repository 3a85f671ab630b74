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
