"""The run folder is one unit (designer.rundir; issue 11.5).

References: the semantics are those of rename(2) and renameat2(2) (Linux man-pages: "If
newpath already exists, it will be atomically replaced"; RENAME_EXCHANGE "atomically exchange
oldpath and newpath"). The tests prove the consequence by SIGKILLing real processes at every
named step (designer.rundir.FAULT_STEPS) and checking every file of the folder afterwards: its
content's generation tag, its sha256 against the run marker, and that no file of another run
is beside it; then that the next run cleans up.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from designer import rundir
from designer.rundir import (
    FALLBACK_ENV,
    FAULT_ENV,
    FAULT_STEPS,
    MARKER,
    STAGING_MARKER,
    OutputFolderError,
    RunFolder,
    verify_run_folder,
    write_file_atomic,
)
from tests.conftest import PLATFORM_DATA, REPO

SET_OLD = ("models.json", "gains.json", "validation.json", "report.html")
SET_NEW = ("models.json", "synthesis.json", "gains.json")  # no report: like --no-report

def write_generation(out, gen, names: str) -> None:
    """Write one run: every file of ``names`` (comma-separated) holds its generation tag."""
    with RunFolder(out, command="test") as run:
        for n in names.split(","):
            write_file_atomic(run.file(n), (f"gen {gen} {n}\n" * 2000).encode())
        run.commit()


#: the same writer in a process of its own, to be killed
WRITER = "import sys; from tests.test_rundir import write_generation; write_generation(*sys.argv[1:])"


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in (FAULT_ENV, FALLBACK_ENV)}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update({k: v for k, v in extra.items() if v is not None})
    return env


def _write_run(out: Path, gen: int, names, *, fault=None, fallback=False) -> int:
    if fault is None:  # in this process: only a run that is killed needs its own
        saved = os.environ.pop(FALLBACK_ENV, None)
        try:
            if fallback:
                os.environ[FALLBACK_ENV] = "1"
            write_generation(out, gen, ",".join(names))
        finally:
            os.environ.pop(FALLBACK_ENV, None)
            if saved is not None:
                os.environ[FALLBACK_ENV] = saved
        return 0
    env = _env(DESIGNER_FAULT_AT=fault, DESIGNER_RUNDIR_FALLBACK="1" if fallback else None)
    proc = subprocess.run([sys.executable, "-c", WRITER, str(out), str(gen), ",".join(names)],
                          env=env, capture_output=True, text=True, timeout=60, cwd=REPO)
    assert proc.returncode in (0, -signal.SIGKILL), proc.stderr
    return proc.returncode


def _generation(out: Path) -> int:
    """The one generation every file of ``out`` belongs to (asserts the set is complete)."""
    marker = verify_run_folder(out)  # every listed file present with its sha256, nothing else
    names = sorted(p.name for p in out.iterdir() if p.name != MARKER)
    gens = {(out / n).read_text().split()[1] for n in names}
    assert len(gens) == 1, f"files of different runs side by side: {names} {gens}"
    gen = int(gens.pop())
    assert tuple(sorted(names)) == tuple(sorted(SET_OLD if gen == 1 else SET_NEW)), names
    for n in names:  # the content is the whole file that generation wrote
        assert (out / n).read_text() == f"gen {gen} {n}\n" * 2000
    assert sorted(marker["files"]) == sorted(set(names) - rundir.DERIVED_NAMES)
    return gen


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if ".designer-" in p.name)


# which steps each path reaches, and which generation OUT holds right after a kill there
EXCHANGE_OUTCOME = {"staging-created": 1, "file-tmp": 1, "file-renamed": 1, "file-renamed:3": 1,
                    "file-tmp:3": 1, "manifest-written": 1, "unmarked": 1, "exchanged": 2,
                    "old-removing": 2, "committed": 2}
FALLBACK_OUTCOME = {**{k: v for k, v in EXCHANGE_OUTCOME.items() if k not in ("exchanged",)},
                    "previous-moved": None, "new-moved": 2}


def test_fault_steps_are_all_exercised():
    steps = {s.split(":")[0] for s in [*EXCHANGE_OUTCOME, *FALLBACK_OUTCOME]}
    assert steps == set(FAULT_STEPS)


@pytest.mark.parametrize(("fallback", "fault"), [(False, f) for f in EXCHANGE_OUTCOME]
                         + [(True, f) for f in FALLBACK_OUTCOME])
def test_sigkill_at_every_step_leaves_a_complete_old_or_new_set(tmp_path, fallback, fault):
    if not fallback and not rundir.exchange_supported(tmp_path):
        pytest.skip("renameat2(RENAME_EXCHANGE) not available here")
    out = tmp_path / "out"
    assert _write_run(out, 1, SET_OLD, fallback=fallback) == 0
    assert _generation(out) == 1
    old_id = json.loads((out / MARKER).read_text())["run_id"]

    rc = _write_run(out, 2, SET_NEW, fault=fault, fallback=fallback)
    assert rc == -signal.SIGKILL, f"step {fault} was not reached"
    expected = (EXCHANGE_OUTCOME if not fallback else FALLBACK_OUTCOME)[fault]
    if expected is None:
        # the instant between the fallback's two renames: OUT is missing, the previous run is
        # complete beside it and the next run's recovery rule restores it
        assert not out.exists()
        prev = tmp_path / ".out.designer-previous"
        assert _generation(prev) == 1
        RunFolder(out, command="probe").begin().abort()
        expected = 1
    assert _generation(out) == expected
    new_id = json.loads((out / MARKER).read_text())["run_id"]
    assert (new_id == old_id) == (expected == 1)

    # the next run cleans every leftover of the killed one and writes a complete set
    assert _write_run(out, 1, SET_OLD, fallback=fallback) == 0
    assert _generation(out) == 1
    assert _leftovers(tmp_path) == []


def test_killed_rerender_in_place_keeps_the_set_and_is_cleaned(tmp_path):
    out = tmp_path / "out"
    assert _write_run(out, 1, SET_OLD) == 0
    script = ("import sys; from designer.rundir import prepare_rerender, write_file_atomic;"
              "d = prepare_rerender(sys.argv[1], 'report.html');"
              "write_file_atomic(d / 'report.html', ('gen 1 report.html\\n' * 2000).encode())")
    proc = subprocess.run([sys.executable, "-c", script, str(out)], env=_env(DESIGNER_FAULT_AT="file-tmp"),
                          capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL
    tmp = [p.name for p in out.iterdir() if ".designer-tmp-" in p.name]
    assert len(tmp) == 1  # the killed writer's temporary file, beside the intact set
    shutil.move(out / tmp[0], tmp_path / tmp[0])
    assert _generation(out) == 1
    shutil.move(tmp_path / tmp[0], out / tmp[0])
    rundir.prepare_rerender(out, "report.html")  # the next re-render removes it
    assert _generation(out) == 1


# ----------------------------------------------------------------------------------------
# the CLI goes through it: identify and design, killed during the swap
# ----------------------------------------------------------------------------------------
def _designer(args, cwd, **env):
    return subprocess.run([sys.executable, "-m", "designer.cli", *map(str, args)], cwd=cwd,
                          env=_env(**env), capture_output=True, text=True, timeout=300)


def _na(out: Path) -> int:
    verify_run_folder(out)
    return json.loads((out / "models.json").read_text())["models"][0]["arx"]["na"]


def _main(args) -> int:
    import warnings

    from designer.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return main([str(a) for a in args])


@pytest.mark.parametrize(("fault", "fallback", "na_after"),
                         [("exchanged", False, 3), ("previous-moved", True, None)])
def test_identify_killed_during_the_swap(tmp_path, monkeypatch, fault, fallback, na_after):
    rec = PLATFORM_DATA / "symmetric.csv"
    out = tmp_path / "out"
    fb = "1" if fallback else None
    if fallback:
        monkeypatch.setenv(FALLBACK_ENV, "1")
    base = ["identify", rec, "--out", out, "--nb", "2", "--nk", "0"]
    assert _main([*base, "--na", "2"]) == 0
    proc = _designer([*base, "--na", "3"], tmp_path, DESIGNER_FAULT_AT=fault, DESIGNER_RUNDIR_FALLBACK=fb)
    assert proc.returncode == -signal.SIGKILL
    if na_after is None:
        assert not out.exists() and _na(tmp_path / ".out.designer-previous") == 2
    else:
        assert _na(out) == na_after
    assert _main([*base, "--na", "1"]) == 0
    assert _na(out) == 1 and _leftovers(tmp_path) == []


def test_design_set_is_replaced_whole_no_report_survives(tmp_path, capsys):
    # issue 11.5: "--no-report leaves the previous run's report.html beside new artifacts"
    for f in ("symmetric.csv", "no_payload.csv"):
        shutil.copy(PLATFORM_DATA / f, tmp_path / f)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[[recordings]]\npath = "symmetric.csv"\n[[recordings]]\npath = "no_payload.csv"\n'
                   "[identification]\nna = 3\nnb = 2\nnk = 0\n[validation]\ninterior_points = 2\n")
    out = tmp_path / "out"
    assert _main(["design", cfg, "--out", out, "--quiet"]) == 0
    assert (out / "report.html").is_file()
    first = verify_run_folder(out)["run_id"]
    proc = _designer(["design", cfg, "--out", out, "--quiet", "--no-report"], tmp_path,
                     DESIGNER_FAULT_AT="old-removing")
    assert proc.returncode == -signal.SIGKILL
    marker = verify_run_folder(out)
    assert marker["run_id"] != first and marker["command"] == "design"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MARKER, "models.json", "synthesis.json", "gains.json", "validation.json"])
    assert _leftovers(tmp_path)  # the old run, partly removed, at the staging name
    assert _main(["report", out]) == 0  # re-rendered inside the run: still the same run
    assert verify_run_folder(out)["run_id"] == marker["run_id"] and (out / "report.html").is_file()
    RunFolder(out, command="design").begin().abort()  # the next run removes the leftover
    assert _leftovers(tmp_path) == []


# ----------------------------------------------------------------------------------------
# in-process semantics
# ----------------------------------------------------------------------------------------
def _run(out, files: dict, **kw) -> list[Path]:
    with RunFolder(out, command="test", **kw) as run:
        for name, text in files.items():
            write_file_atomic(run.file(name), text)
        return run.commit()


def _snapshot(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(d.rglob("*"))}


def test_new_folder_marker_and_paths(tmp_path):
    out = tmp_path / "a" / "b" / "out"  # missing parents are created
    written = _run(out, {"gains.json": "{}", "models.json": "{}", "report.html": "<html>"})
    assert written == [out / "models.json", out / "gains.json", out / "report.html"]
    m = verify_run_folder(out)
    assert m["command"] == "test" and len(m["run_id"]) == 32 and m["derived"] == ["report.html"]
    assert set(m["files"]) == {"models.json", "gains.json"}
    assert _leftovers(out.parent) == []


def test_second_run_replaces_the_set(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1", "report.html": "1"})
    _run(out, {"models.json": "2", "synthesis.json": "2"})
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "models.json", "synthesis.json"]
    assert (out / "models.json").read_text() == "2"


def test_fallback_two_renames_replace_the_set(tmp_path, monkeypatch):
    monkeypatch.setenv(FALLBACK_ENV, "1")
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    _run(out, {"gains.json": "2"})
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "gains.json"]
    assert _leftovers(tmp_path) == []


def test_exception_inside_the_run_leaves_the_previous_run(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    before = _snapshot(tmp_path)
    with pytest.raises(ZeroDivisionError), RunFolder(out, command="test") as run:
        write_file_atomic(run.file("models.json"), "2")
        1 / 0  # noqa: B018
    assert _snapshot(tmp_path) == before


def test_full_disk_while_writing_is_an_output_folder_error(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    before = _snapshot(tmp_path)
    with pytest.raises(OutputFolderError, match=r"output folder '.*out': cannot write the run's files "
                       r"\(No space left on device\); the previous run is unchanged"):
        with RunFolder(out, command="test"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert _snapshot(tmp_path) == before


def test_symlinked_output_folder_is_followed(tmp_path):
    real = tmp_path / "runs" / "r1"
    _run(real, {"models.json": "1"})
    (tmp_path / "latest").symlink_to(real)
    _run(tmp_path / "latest", {"models.json": "2"})
    assert (tmp_path / "latest").is_symlink() and (real / "models.json").read_text() == "2"


def test_legacy_folder_of_an_older_version_is_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "models.json").write_text('{\n "schema_version": 1,\n "models": []\n}\n')
    (out / "report.html").write_text("<html>")
    (out / ".designer-staging-abc123").mkdir()  # killed run of the old in-folder staging
    (out / ".models.json.x1y2.tmp").write_text("partial")
    _run(out, {"gains.json": "2"})
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "gains.json"]


@pytest.mark.parametrize("content", [{"notes.txt": "mine"}, {"report.html": "my own page"},
                                     {"models.json": "not an artifact"}, {"sub/data.csv": "1,2"}])
def test_a_users_folder_is_never_swapped_away(tmp_path, content):
    out = tmp_path / "out"
    for name, text in content.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    before = _snapshot(tmp_path)
    first = next(iter(content)).split("/")[0]
    with pytest.raises(OutputFolderError, match=rf"output folder '.*out': holds files that designer did "
                       rf"not write \('{first}'\); choose an empty or new folder"):
        _run(out, {"models.json": "x"})
    assert _snapshot(tmp_path) == before


def test_a_file_added_to_the_run_folder_by_the_user_is_kept(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    (out / "my notes.txt").write_text("keep me")
    with pytest.raises(OutputFolderError, match="my notes.txt"):
        _run(out, {"models.json": "2"})
    assert (out / "my notes.txt").read_text() == "keep me" and (out / "models.json").read_text() == "1"


def test_a_file_added_during_the_run_stops_the_swap(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    with pytest.raises(OutputFolderError, match=r"holds files that designer did not write \('late.txt'\), "
                       "added during the run"):
        with RunFolder(out, command="test") as run:
            write_file_atomic(run.file("models.json"), "2")
            (out / "late.txt").write_text("user")
            run.commit()
    assert (out / "models.json").read_text() == "1" and _leftovers(tmp_path) == []


def test_current_folder_refused(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.chdir(out)
    for arg in (".", str(out), str(tmp_path)):
        with pytest.raises(OutputFolderError, match="is the current folder or holds it"):
            RunFolder(arg, command="test").begin()
    assert list(out.iterdir()) == [] and _leftovers(tmp_path) == []


def test_path_problems_refused_before_anything_is_written(tmp_path):
    (tmp_path / "file").write_text("x")
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    cases = {"file": "expected a folder, got a regular file",
             "fifo": r"expected a folder, got a FIFO \(named pipe\)",
             "dangling": r"is a dangling symbolic link \(-> .*nowhere\)",
             "file/sub": r"its parent '.*file' is a regular file, expected a folder"}
    before = _snapshot(tmp_path)
    for name, msg in cases.items():
        with pytest.raises(OutputFolderError, match=rf"^output folder '.*{name}': {msg}"):
            RunFolder(tmp_path / name, command="test").begin()
    assert _snapshot(tmp_path) == before


def test_no_free_space_refused(tmp_path, monkeypatch):
    real = shutil.disk_usage
    monkeypatch.setattr(rundir.shutil, "disk_usage",
                        lambda p: real(p)._replace(free=1_000_000))
    with pytest.raises(OutputFolderError, match=r"only 976.6 KB free on its filesystem, the run needs "
                       r"about 16.0 MB"):
        RunFolder(tmp_path / "out", command="test").begin()
    assert list(tmp_path.iterdir()) == []


def test_read_only_filesystem_refused(tmp_path, monkeypatch):
    class _Ro:
        f_flag = os.ST_RDONLY

    monkeypatch.setattr(rundir.os, "statvfs", lambda p: _Ro())
    with pytest.raises(OutputFolderError, match=r"its parent '.*' is on a read-only file system"):
        RunFolder(tmp_path / "out", command="test").begin()


def test_unwritable_parent_refused(tmp_path, monkeypatch):
    parent = tmp_path / "locked"
    parent.mkdir()
    if os.geteuid() == 0:  # root ignores permission bits: simulate what access(2) says
        monkeypatch.setattr(rundir.os, "access", lambda p, mode: False)
    else:
        parent.chmod(0o555)
    try:
        with pytest.raises(OutputFolderError, match=r"its parent '.*locked' is not writable"):
            RunFolder(parent / "out", command="test").begin()
    finally:
        parent.chmod(0o755)
    assert list(parent.iterdir()) == []


def test_staging_that_cannot_be_created_is_an_output_folder_error(tmp_path, monkeypatch):
    def refuse(p, *a, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(p))

    monkeypatch.setattr(rundir.os, "mkdir", refuse)
    with pytest.raises(OutputFolderError, match=r"cannot create the run's staging folder in .*"
                       r"\(Permission denied\)"):
        RunFolder(tmp_path / "out", command="test").begin()


def test_mount_point_refused(tmp_path, monkeypatch):
    (tmp_path / "mnt").mkdir()
    monkeypatch.setattr(rundir.os.path, "ismount", lambda p: Path(p).name == "mnt")
    with pytest.raises(OutputFolderError, match=r"is a mount point.*--out .*mnt/run"):
        RunFolder(tmp_path / "mnt", command="test").begin()


def _fake_staging(parent: Path, pid: int, start) -> Path:
    d = parent / f".out.designer-staging-{pid}-0123abcd"
    d.mkdir()
    (d / STAGING_MARKER).write_text(json.dumps({"tool": "robust-designer", "pid": pid, "start_time": start,
                                                "host": socket.gethostname()}))
    return d


def test_staging_of_a_live_run_is_kept_dead_or_reused_pid_removed(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        start = rundir._proc_start(proc.pid)
        live = _fake_staging(tmp_path, proc.pid, start)
        reused = tmp_path / f".out.designer-staging-{proc.pid}-4567cdef"  # same pid, other start time
        reused.mkdir()
        other_start = (start or 0) + 12345
        (reused / STAGING_MARKER).write_text(json.dumps({"pid": proc.pid, "start_time": other_start}))
        other = tmp_path / f".other.designer-staging-{2 ** 22 + 7}-89abcdef"  # another output folder's
        other.mkdir()
        _run(tmp_path / "out", {"models.json": "1"})
        assert live.is_dir() and other.is_dir()
        assert not reused.exists() or start is None
    finally:
        proc.kill()
        proc.wait()
    _run(tmp_path / "out", {"models.json": "2"})
    assert not live.exists() and other.is_dir()


def test_recovery_rule_of_the_fallback(tmp_path):
    out = tmp_path / "out"
    _run(out, {"models.json": "1"})
    prev = tmp_path / ".out.designer-previous"
    out.rename(prev)  # as if killed between the two renames
    RunFolder(out, command="test").begin().abort()
    assert (out / "models.json").read_text() == "1" and not prev.exists()
    shutil.copytree(out, prev)  # as if killed after the second rename
    _run(out, {"models.json": "2"})
    assert (out / "models.json").read_text() == "2" and _leftovers(tmp_path) == []


def test_abort_removes_staging_and_created_parents(tmp_path):
    run = RunFolder(tmp_path / "a" / "b" / "out", command="test").begin()
    assert run.path.is_dir() and (run.path / STAGING_MARKER).is_file()
    run.abort()
    assert list(tmp_path.iterdir()) == []


def test_run_file_names_are_plain(tmp_path):
    with RunFolder(tmp_path / "out", command="test") as run:
        for bad in ("../x", "a/b", "", MARKER, STAGING_MARKER):
            with pytest.raises(ValueError):
                run.file(bad)


def test_two_runs_in_flight_last_commit_wins_nothing_left(tmp_path):
    out = tmp_path / "out"
    a = RunFolder(out, command="test").begin()
    b = RunFolder(out, command="test").begin()  # b's cleanup leaves a's live staging alone
    assert a.path.is_dir()
    write_file_atomic(a.file("models.json"), "a")
    write_file_atomic(b.file("gains.json"), "b")
    a.commit()
    b.commit()
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "gains.json"]
    assert _leftovers(tmp_path) == []


def test_a_marker_naming_paths_outside_is_not_a_run_marker(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"tool": "robust-designer", "files": {"../victim": {}}}))
    assert rundir.read_marker(out) is None
    with pytest.raises(OutputFolderError, match=r"holds files that designer did not write \('\.designer-run"):
        RunFolder(out, command="test").begin()
