import json
import multiprocessing
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from slapsig.errors import SlapsigError
from slapsig.output import MANIFEST, atomic_dir, check_output, write_json


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _manifest(folder: Path) -> list[str]:
    return json.loads((folder / MANIFEST).read_text())["files"]


def test_success_moves_into_place_with_umask_permissions_and_a_manifest(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        write_json(tmp / "summary.json", {"x": float("nan"), "n": 3})
        assert not (out / "summary.json").exists()
    assert (out / "summary.json").read_text().strip().startswith("{")
    assert _manifest(out) == ["summary.json"]
    assert _entries(out) == sorted([MANIFEST, "summary.json"])
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((out / "summary.json").stat().st_mode) == 0o666 & ~umask


def test_failure_leaves_old_output_and_no_temporary(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        (tmp / "old.txt").write_text("keep")
    before = _entries(out)
    with pytest.raises(RuntimeError), atomic_dir(out) as tmp:
        (tmp / "partial.csv").write_text("x")
        raise RuntimeError("boom")
    assert _entries(out) == before
    assert (out / "old.txt").read_text() == "keep"


def test_failure_in_a_new_folder_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic_dir(tmp_path / "new") as tmp:
        (tmp / "partial.csv").write_text("x")
        raise RuntimeError("boom")
    assert _entries(tmp_path) == []


def test_existing_folder_not_written_by_slapsig_is_refused(tmp_path):
    # `slapsig analyse --out .` in a folder of one's own files: refused, nothing touched
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "run12.tdms").write_bytes(b"data")
    with pytest.raises(SlapsigError, match=r"not written by slapsig.*--overwrite"):
        check_output(tmp_path)
    with pytest.raises(SlapsigError, match="not written by slapsig"), atomic_dir(tmp_path, overwrite=False):
        pytest.fail("the block must not run")
    assert _entries(tmp_path) == ["notes.txt", "run12.tdms"]


def test_overwrite_adds_slapsig_files_and_keeps_the_others(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with atomic_dir(tmp_path, overwrite=True) as tmp:
        (tmp / "events.csv").write_text("a")
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "events.csv").read_text() == "a"
    assert _manifest(tmp_path) == ["events.csv"]
    # the folder is slapsig's now: a rerun needs no --overwrite and replaces only its own file
    with atomic_dir(tmp_path) as tmp:
        (tmp / "events.csv").write_text("b")
    assert (tmp_path / "events.csv").read_text() == "b"
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_overwrite_never_replaces_a_file_slapsig_did_not_write(tmp_path):
    (tmp_path / "report.html").write_text("my own report")
    match = r"report.html is there and not written by slapsig"
    with pytest.raises(SlapsigError, match=match), atomic_dir(tmp_path, overwrite=True) as tmp:
        (tmp / "report.html").write_text("ours")
    assert (tmp_path / "report.html").read_text() == "my own report"
    assert _entries(tmp_path) == ["report.html"]  # no manifest, lock or temporary folder added


def test_rerun_replaces_listed_files_removes_stale_ones_and_keeps_added_ones(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("1")
        (tmp / "b.csv").write_text("1")
        (tmp / "figs").mkdir()
        (tmp / "figs" / "x.png").write_text("1")
    (out / "my_notes.txt").write_text("keep")  # the user adds a file to slapsig's folder
    with atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("2")
        (tmp / "figs").mkdir()
        (tmp / "figs" / "y.png").write_text("2")
    assert (out / "a.csv").read_text() == "2"
    assert not (out / "b.csv").exists()  # slapsig's, no longer written
    assert _entries(out / "figs") == ["y.png"]
    assert (out / "my_notes.txt").read_text() == "keep"
    assert _manifest(out) == ["a.csv", "figs"]


def test_output_that_would_replace_an_input_is_refused(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        (tmp / "levels.csv").write_text("x")
    inp = out / "levels.csv"  # an earlier output used as this run's input
    with pytest.raises(SlapsigError, match="would replace the input"), atomic_dir(out, inputs=(inp,)) as tmp:
        (tmp / "levels.csv").write_text("y")
    assert inp.read_text() == "x"
    # an input that merely lies in the folder is not touched, so it is fine
    (tmp_path / "data").mkdir()
    rec = tmp_path / "data" / "rec.tdms"
    rec.write_bytes(b"x")
    with atomic_dir(tmp_path / "data", inputs=(rec,), overwrite=True) as tmp:
        (tmp / "events.csv").write_text("e")
    assert rec.read_bytes() == b"x"
    with pytest.raises(SlapsigError, match="is the input"):
        check_output(rec, inputs=(rec,))


def test_output_whose_parent_is_a_file_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    from slapsig import analysis
    from slapsig.cli import main

    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(SlapsigError, match="is a file, not a folder"):
        check_output(f / "sub" / "out")

    def no_work(*a, **k):
        raise AssertionError("the analysis ran before the output was checked")

    monkeypatch.setattr(analysis, "analyse", no_work)
    assert main(["analyse", "--out", str(f / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: output folder") and "is a file" in err[0]
    assert _entries(tmp_path) == ["file.txt"]


@pytest.mark.parametrize("command", ["simulate", "mobility"])
def test_other_writing_commands_check_the_output_first(tmp_path, capsys, command):
    from slapsig.cli import main

    f = tmp_path / "file.txt"
    f.write_text("x")
    args = (
        ["simulate", "--engine", "honda-crf450r", "--rpm", "3000"]
        if command == "simulate"
        else ["mobility", str(f), "--force", "f", "--response", "a"]
    )
    assert main([*args, "--out", str(f / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file, not a folder" in err[0]


_CHILD = """
import sys, time
from pathlib import Path
import slapsig.commands.info as info
from slapsig.cli import main
from slapsig.output import atomic_dir

def run(args):
    with atomic_dir(sys.argv[1]) as tmp:
        (tmp / "partial.csv").write_text("x")
        print("ready", flush=True)
        time.sleep(60)
    return 0

info.run = run
sys.exit(main(["info"]))
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_terminated_run_leaves_no_temporary_folder(tmp_path, sig):
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    p = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        assert p.stdout.readline().strip() == "ready"
        assert any(e.name.startswith(".slapsig-tmp.") for e in out.iterdir())
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == (143 if sig == signal.SIGTERM else 130)
    assert err.strip().splitlines()[-1].startswith("error: ") and "nothing was written" in err
    assert not out.exists()  # the folder this run made is gone with its temporary folder


def test_a_killed_runs_temporary_folder_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("1")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = out / f".slapsig-tmp.{dead.pid}.abc"
    stale.mkdir()
    (stale / "partial.csv").write_text("x")
    with atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("2")
    assert _entries(out) == sorted([MANIFEST, "a.csv"])


def _finish_at(out: str, start: float, k: int) -> None:
    with atomic_dir(out) as tmp:
        for name in ("events.csv", "cycles.csv", "summary.json"):
            (tmp / name).write_text(str(k))
        (tmp / "figures").mkdir()
        (tmp / "figures" / "a.png").write_text(str(k))
        time.sleep(max(0.0, start - time.time()))


def test_concurrent_runs_on_one_output_all_succeed_and_leave_one_complete_result(tmp_path):
    ctx = multiprocessing.get_context("fork")
    for trial in range(4):
        out = tmp_path / f"out{trial}"
        start = time.time() + 0.5
        procs = [ctx.Process(target=_finish_at, args=(str(out), start, k)) for k in range(6)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(60)
        assert [p.exitcode for p in procs] == [0] * 6
        assert _entries(out) == sorted([MANIFEST, "cycles.csv", "events.csv", "figures", "summary.json"])
        # every file from the same (last) run
        values = {(out / n).read_text() for n in ("events.csv", "cycles.csv", "summary.json")}
        assert len(values) == 1 and (out / "figures" / "a.png").read_text() in values
