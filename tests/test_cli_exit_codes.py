"""Exit codes and error lines of the ``designer`` CLI for hostile invocations (issue 11.4, 11.6).

Every case of :data:`CASES` is one bad invocation; each must give the expected exit code,
exactly one line on stderr that names the file / option and says what was expected, no
traceback, nothing written anywhere, and the previous run's artifacts untouched. The reference
for the expected behaviour is the contract in DESIGN.md ("Exit 0 success, 1 design failed,
2 bad input or usage. Errors: one line on stderr naming the file / field and what was
expected; no traceback unless --debug") plus the internal-error code 3 of issue 11.4.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from designer import cli, rundir
from designer.artifacts import MAX_INT_DIGITS, MAX_JSON_DEPTH, loads_json, read_json
from designer.cli import EXIT_BAD_INPUT, EXIT_DESIGN_FAILED, EXIT_INTERNAL, EXIT_OK, main
from designer.guards import NumericInputError, numeric_input
from identification.errors import ConfigError
from tests.conftest import PLATFORM_DATA, REPO

REC = PLATFORM_DATA / "symmetric.csv"
PLANT = REPO / "data" / "plants" / "thesis_polytope.json"
#: alarm guard (s) of an in-process case: a FIFO that is opened would block forever
HANG_GUARD_S = 60


# ----------------------------------------------------------------------------------------
# fixtures: hostile files, a previous run, a snapshot of everything
# ----------------------------------------------------------------------------------------
def _plant_text(mutate) -> str:
    doc = json.loads(PLANT.read_text())
    return mutate(doc) if callable(mutate) else mutate


def _deep(n: int) -> str:
    return "[" * n + "]" * n


BAD_PLANT_TEXTS = {
    "deep.json": '{"vertices": ' + _deep(1000) + "}",
    "deep70.json": '{"vertices": [{"A": ' + _deep(70) + "}]}",
    "nan.json": '{"vertices": [{"A": [[NaN]], "B1": [[1]], "B2": [[1]], "C1": [[1]]}]}',
    "huge.json": '{"vertices": [{"A": [[1e400]], "B1": [[1]], "B2": [[1]], "C1": [[1]]}]}',
    "dupkey.json": '{"vertices": [{"A": [[1]], "A": [[2]], "B1": [[1]], "B2": [[1]], "C1": [[1]]}]}',
    "surrogate.json": '{"labels": ["\\ud800"], "vertices": []}',
    "list.json": "[1, 2, 3]",
    "notjson.json": "vertices = 3",
    "empty.json": "",
    "latin1.json": '{"labels": ["caf\xe9"]}',
}


@pytest.fixture
def world(tmp_path, monkeypatch):
    """tmp_path/in: hostile inputs; tmp_path/prev: a previous run; cwd = tmp_path."""
    d = tmp_path / "in"
    d.mkdir()
    (d / "adir").mkdir()
    os.mkfifo(d / "fifo")
    (d / "dangling").symlink_to(d / "nowhere")
    (d / "unreadable.csv").write_text(REC.read_text())
    (d / "unreadable.csv").chmod(0)
    (d / "file").write_text("x")
    sparse = d / "sparse.json"
    with open(sparse, "wb") as fh:  # 65 MB, sparse: refused by size before any read
        fh.truncate(65 * 1024 * 1024)
    for name, text in BAD_PLANT_TEXTS.items():
        if name == "latin1.json":
            (d / name).write_bytes(text.encode("latin-1"))
        elif text is not None:
            (d / name).write_text(text)
    doc = json.loads(PLANT.read_text())
    doc["vertices"][0]["A"][0][0] = int("9" * 400)
    (d / "bigint.json").write_text(json.dumps(doc))
    (d / "deep.toml").write_text("a = " + _deep(2000) + "\n")
    (d / "bigint.toml").write_text("name = 'x'\n[controller]\ndt = " + "9" * 5000 + "\n")
    (d / "garbage.toml").write_bytes(bytes(range(256)) * 8)
    (d / "user").mkdir()
    (d / "user" / "thesis.tex").write_text("mine")
    # a run folder for `designer report` with one hostile artifact each
    for name, files in {
        "rep_fifo": {"models.json": "fifo"}, "rep_deep": {"models.json": '{"models": ' + _deep(1000) + "}"},
        "rep_bigint": {"gains.json": '{"dt": ' + "9" * 400 + "}"},
        "rep_dangling": {"models.json": "dangling"}, "rep_dir_report": {"report.html": "dir"},
        "rep_huge": {"validation.json": '{"summary": [-1e999]}'}, "rep_empty": {}}.items():
        r = d / name
        r.mkdir()
        (r / "synthesis.json").write_text(json.dumps({"schema_version": 1, "status": "certified"}))
        for fname, content in files.items():
            if content == "fifo":
                os.mkfifo(r / fname)
            elif content == "dangling":
                (r / fname).symlink_to(r / "missing-target.json")
            elif content == "dir":
                (r / fname).mkdir()
            else:
                (r / fname).write_text(content)
        if name == "rep_empty":
            (r / "synthesis.json").unlink()
    cfg = d / "good.toml"
    shutil.copy(REC, d / "symmetric.csv")
    cfg.write_text('[[recordings]]\npath = "symmetric.csv"\n[identification]\nna = 2\nnb = 2\nnk = 0\n')
    # a previous run that no bad invocation may touch
    with rundir.RunFolder(tmp_path / "prev", command="identify") as run:
        for n in ("models.json", "synthesis.json", "gains.json", "validation.json", "report.html"):
            rundir.write_file_atomic(run.file(n), f'{{"schema_version": 1, "old": "{n}"}}')
        run.commit()
    monkeypatch.chdir(tmp_path)
    real_access = os.access

    def access(p, mode, *a, **k):  # root reads everything: make 'unreadable' so for access(2)
        if Path(p).name.startswith("unreadable"):
            return False
        return real_access(p, mode, *a, **k)

    monkeypatch.setattr(os, "access", access)
    return tmp_path


def _snapshot(root: Path) -> dict:
    """Every entry under ``root``: type, and content hash of regular files (FIFOs never opened)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            st = os.lstat(p)
            rel = p.relative_to(root).as_posix()
            if stat.S_ISREG(st.st_mode):
                try:
                    with open(p, "rb") as fh:
                        out[rel] = ("file", st.st_size, hashlib.sha256(fh.read(1 << 16)).hexdigest())
                except PermissionError:
                    out[rel] = ("file", st.st_size, st.st_mtime_ns)
            elif stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            else:
                out[rel] = (stat.S_IFMT(st.st_mode),)
    return out


# ----------------------------------------------------------------------------------------
# the table: (id, argv, exit code, substrings the single error line must contain)
# {prev} is the previous run folder, {in} the folder of hostile inputs
# ----------------------------------------------------------------------------------------
I, S, D = "identify", "synthesize", "design"
ID = [I, str(REC), "--na", "2", "--nb", "2", "--nk", "0", "--out", "prev"]
CASES = [
    # recordings
    ("rec-directory", [I, "in/adir", "--out", "prev"], 2, ["recording 'adir'", "expected a regular file",
                                                             "directory"]),
    ("rec-fifo", [I, "in/fifo", "--out", "prev"], 2, ["recording 'fifo'", "FIFO"]),
    ("rec-dev-zero", [I, "/dev/zero", "--out", "prev"], 2, ["recording 'zero'", "device"]),
    ("rec-missing", [I, "in/missing.csv", "--out", "prev"], 2, ["recording 'missing.csv'", "file not found"]),
    ("rec-dangling", [I, "in/dangling", "--out", "prev"], 2,
     ["recording 'dangling'", "dangling symbolic link"]),
    ("rec-unreadable", [I, "in/unreadable.csv", "--out", "prev"], 2, ["recording 'unreadable.csv'",
                                                                        "permission denied"]),
    ("validation-fifo", [*ID, "--validation", "in/fifo"], 2, ["validation recording 'fifo'", "FIFO"]),
    ("validation-count", [I, str(REC), str(REC), "--validation", str(REC), "--out", "prev"], 2,
     ["--validation given 1 time(s) for 2 recording(s)"]),
    # options
    ("dt-negative", [*ID, "--dt", "-1"], 2, ["argument --dt", "expected a sample time in seconds", "'-1'"]),
    ("dt-nan", [*ID, "--dt", "nan"], 2, ["argument --dt", "'nan'"]),
    ("dt-overflow", [*ID, "--dt", "1e400"], 2, ["argument --dt", "'1e400'"]),
    ("dt-tiny", [*ID, "--dt", "1e-300"], 2, ["argument --dt", "between 1e-09 and 1e+06"]),
    ("dt-text", [*ID, "--dt", "fast"], 2, ["argument --dt", "'fast'"]),
    ("na-100", [I, str(REC), "--na", "100", "--nb", "2", "--nk", "0", "--out", "prev"], 2,
     ["argument --na", "between 0 and 30", "100"]),
    ("na-negative", [I, str(REC), "--na", "-1", "--nb", "2", "--nk", "0", "--out", "prev"], 2,
     ["argument --na"]),
    ("nb-zero", [I, str(REC), "--na", "1", "--nb", "0", "--nk", "0", "--out", "prev"], 2,
     ["argument --nb", "between 1 and 30"]),
    ("nk-400-digits", [I, str(REC), "--na", "1", "--nb", "1", "--nk", "9" * 400, "--out", "prev"], 2,
     ["argument --nk", "between 0 and 30"]),
    ("nk-5000-digits", [I, str(REC), "--na", "1", "--nb", "1", "--nk", "9" * 5000, "--out", "prev"], 2,
     ["argument --nk", "expected an input delay"]),
    ("na-max-1000", [I, str(REC), "--na-max", "1000", "--out", "prev"], 2, ["argument --na-max", "30"]),
    ("na-float", [I, str(REC), "--na", "2.5", "--nb", "1", "--nk", "0", "--out", "prev"], 2,
     ["argument --na", "an integer", "'2.5'"]),
    ("partial-orders", [I, str(REC), "--na", "3", "--out", "prev"], 2, ["--na, --nb, --nk", "give all three",
                                                                          "got --na only"]),
    ("prewarp-zero", [*ID, "--prewarp", "0"], 2, ["argument --prewarp", "rad/s"]),
    ("prewarp-inf", [*ID, "--prewarp", "inf"], 2, ["argument --prewarp", "'inf'"]),
    ("criterion", [*ID, "--criterion", "best"], 2, ["argument --criterion", "invalid choice: 'best'"]),
    ("operating-point", [*ID, "--operating-point", "x"], 2, ["argument --operating-point", "invalid choice"]),
    ("time-col-empty", [*ID, "--time-col", ""], 2, ["argument --time-col", "expected a column name"]),
    ("out-empty", [I, str(REC), "--out", ""], 2, ["argument --out", "expected a folder name"]),
    ("out-missing", [I, str(REC)], 2, ["the following arguments are required: --out"]),
    ("unknown-option", [*ID, "--fast"], 2, ["unrecognized arguments: --fast"]),
    ("no-command", [], 2, ["the following arguments are required: command"]),
    ("unknown-command", ["fit"], 2, ["argument command: invalid choice: 'fit'"]),
    ("solver-unknown", [S, str(PLANT), "--out", "prev", "--solver", "GUROBO"], 2,
     ["argument --solver", "expected one of the installed SDP solvers", "CLARABEL", "'GUROBO'"]),
    ("solver-not-sdp", [S, str(PLANT), "--out", "prev", "--solver", "OSQP"], 2,
     ["argument --solver", "'OSQP'"]),
    # output folders
    ("out-is-file", [*ID[:-1], "in/file"], 2,
     ["output folder 'in/file'", "expected a folder, got a regular file"]),
    ("out-is-fifo", [*ID[:-1], "in/fifo"], 2, ["output folder 'in/fifo'", "got a FIFO"]),
    ("out-dangling", [*ID[:-1], "in/dangling"], 2, ["output folder 'in/dangling'", "dangling symbolic link"]),
    ("out-under-file", [*ID[:-1], "in/file/run"], 2,
     ["output folder 'in/file/run'", "its parent", "regular file"]),
    ("out-device", [*ID[:-1], "/dev/null"], 2, ["output folder '/dev/null'", "got a device"]),
    ("out-users-folder", [*ID[:-1], "in/user"], 2, ["output folder 'in/user'", "designer did not write",
                                                     "'thesis.tex'", "choose an empty or new folder"]),
    ("out-cwd", [*ID[:-1], "."], 2, ["output folder '.'", "is the current folder"]),
    ("out-holds-cwd", [*ID[:-1], ".."], 2, ["output folder '..'", "is the current folder or holds it"]),
    ("out-root", [*ID[:-1], "/"], 2, ["output folder '/'", "root of the filesystem"]),
    ("out-full-disk", [*ID[:-1], "new"], 2, ["output folder 'new'", "free on its filesystem",
                                             "the run needs about"]),
    ("out-read-only", [*ID[:-1], "new"], 2, ["output folder 'new'", "read-only file system"]),
    ("out-unwritable", [*ID[:-1], "new"], 2, ["output folder 'new'", "is not writable"]),
    ("design-out-users-folder", [D, "in/good.toml", "--out", "in/user", "--quiet"], 2,
     ["output folder 'in/user'", "'thesis.tex'"]),
    ("synth-out-is-file", [S, str(PLANT), "--out", "in/file"], 2,
     ["output folder 'in/file'", "expected a folder"]),
    # config files
    ("config-directory", [D, "in/adir", "--out", "prev", "--quiet"], 2, ["config 'adir'", "directory"]),
    ("config-fifo", [D, "in/fifo", "--out", "prev", "--quiet"], 2, ["config 'fifo'", "FIFO"]),
    ("config-dev-zero", [D, "/dev/zero", "--out", "prev", "--quiet"], 2, ["config 'zero'", "device"]),
    ("config-missing", [D, "in/none.toml", "--out", "prev", "--quiet"], 2,
     ["config 'none.toml'", "not found"]),
    ("config-dangling", [D, "in/dangling", "--out", "prev", "--quiet"], 2, ["config 'dangling'", "dangling"]),
    ("config-unreadable", [D, "in/unreadable.csv", "--out", "prev", "--quiet"], 2, ["config 'unreadable.csv'",
                                                                                   "permission denied"]),
    ("config-too-big", [D, "in/sparse.json", "--out", "prev", "--quiet"], 2, ["config 'sparse.json'",
                                                                            "larger than the"]),
    ("config-deep", [D, "in/deep.toml", "--out", "prev", "--quiet"], 2,
     ["config 'deep.toml'", "nested too deeply"]),
    ("config-5000-digits", [D, "in/bigint.toml", "--out", "prev", "--quiet"], 2, ["config 'bigint.toml'"]),
    ("config-garbage", [D, "in/garbage.toml", "--out", "prev", "--quiet"], 2, ["config 'garbage.toml'"]),
    # plant files
    ("plant-directory", [S, "in/adir", "--out", "prev"], 2, ["plant file 'in/adir'", "directory"]),
    ("plant-fifo", [S, "in/fifo", "--out", "prev"], 2, ["plant file 'in/fifo'", "FIFO"]),
    ("plant-dev-zero", [S, "/dev/zero", "--out", "prev"], 2, ["plant file '/dev/zero'", "device"]),
    ("plant-missing", [S, "in/none.json", "--out", "prev"], 2, ["plant file 'in/none.json'", "not found"]),
    ("plant-dangling", [S, "in/dangling", "--out", "prev"], 2, ["plant file 'in/dangling'", "dangling"]),
    ("plant-too-big", [S, "in/sparse.json", "--out", "prev"], 2,
     ["plant file 'in/sparse.json'", "byte limit"]),
    ("plant-deep-1000", [S, "in/deep.json", "--out", "prev"], 2, ["in/deep.json", "nested too deeply"]),
    ("plant-deep-70", [S, "in/deep70.json", "--out", "prev"], 2, ["in/deep70.json", "key 'vertices[0].A",
                                                                 f"deeper than {MAX_JSON_DEPTH}"]),
    ("plant-400-digits", [S, "in/bigint.json", "--out", "prev"], 2,
     ["in/bigint.json", "key 'vertices[0].A[0][0]'", "an integer of 400 digits",
      f"at most {MAX_INT_DIGITS} digits"]),
    ("plant-nan", [S, "in/nan.json", "--out", "prev"], 2,
     ["in/nan.json", "A'[0][0]", "non-finite", "expected a finite number"]),
    ("plant-1e400", [S, "in/huge.json", "--out", "prev"], 2, ["in/huge.json", "key 'vertices[0].A[0][0]'",
                                                             "outside the range of a 64-bit float"]),
    ("plant-duplicate-key", [S, "in/dupkey.json", "--out", "prev"], 2,
     ["in/dupkey.json", "key 'A' appears twice"]),
    ("plant-surrogate", [S, "in/surrogate.json", "--out", "prev"], 2, ["in/surrogate.json", "key 'labels[0]'",
                                                                      "unpaired UTF-16 surrogate"]),
    ("plant-list", [S, "in/list.json", "--out", "prev"], 2, ["in/list.json", "expected a JSON object"]),
    ("plant-not-json", [S, "in/notjson.json", "--out", "prev"], 2, ["in/notjson.json", "not valid JSON",
                                                                   "line 1, column 1"]),
    ("plant-empty", [S, "in/empty.json", "--out", "prev"], 2, ["in/empty.json", "not valid JSON"]),
    ("plant-latin1", [S, "in/latin1.json", "--out", "prev"], 2, ["in/latin1.json", "not UTF-8"]),
    # run folders for `designer report`
    ("report-missing", ["report", "in/none"], 2, ["run folder 'in/none'", "no such folder"]),
    ("report-file", ["report", "in/file"], 2, ["run folder 'in/file'", "expected a folder"]),
    ("report-fifo-artifact", ["report", "in/rep_fifo"], 2, ["rep_fifo/models.json", "FIFO"]),
    ("report-deep-artifact", ["report", "in/rep_deep"], 2, ["rep_deep/models.json", "nested too deeply"]),
    ("report-400-digits", ["report", "in/rep_bigint"], 2, ["rep_bigint/gains.json", "key 'dt'",
                                                          "an integer of 400 digits"]),
    ("report-1e400", ["report", "in/rep_huge"], 2, ["rep_huge/validation.json", "key 'summary[0]'",
                                                     "outside the range of a 64-bit float"]),
    ("report-dangling-artifact", ["report", "in/rep_dangling"], 2, ["rep_dangling/models.json", "dangling"]),
    ("report-html-is-dir", ["report", "in/rep_dir_report"], 2, ["rep_dir_report/report.html",
                                                                "expected a regular file", "directory"]),
    ("report-no-artifacts", ["report", "in/rep_empty"], 2, ["rep_empty", "no artifacts to report"]),
]

#: cases whose environment is simulated (root ignores permissions; no real full disk)
PATCHES = {
    "out-full-disk": lambda mp: mp.setattr(rundir.shutil, "disk_usage", lambda p: _usage_free(p, 10)),
    "out-read-only": lambda mp: mp.setattr(rundir.os, "statvfs",
                                           lambda p: type("V", (), {"f_flag": os.ST_RDONLY})()),
    "out-unwritable": lambda mp: mp.setattr(rundir.os, "access", lambda p, m: not m & os.W_OK),
}

_REAL_DISK_USAGE = shutil.disk_usage


def _usage_free(p, free):
    return _REAL_DISK_USAGE(p)._replace(free=free)


def test_the_table_is_large_enough_and_ids_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) >= 40 and len(set(ids)) == len(ids)


def _alarm(signum, frame):
    raise TimeoutError("a CLI case blocked (a FIFO was opened?)")


@pytest.mark.parametrize(("case", "argv", "code", "needles"), CASES, ids=[c[0] for c in CASES])
def test_hostile_invocation(world, capsys, monkeypatch, case, argv, code, needles):
    if case in PATCHES:
        PATCHES[case](monkeypatch)
    before = _snapshot(world)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_GUARD_S)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code, err
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("designer: error: "), line
    assert "Traceback" not in err and "internal error" not in line
    for needle in needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    assert _snapshot(world) == before  # nothing written, the previous run untouched
    rundir.verify_run_folder(world / "prev")


@pytest.mark.parametrize(("argv", "needle"), [
    (["synthesize", "in/fifo", "--out", "o"], "plant file 'in/fifo'"),
    (["design", "in/fifo", "--out", "o", "--quiet"], "config 'fifo'"),
    (["identify", "in/fifo", "--out", "o"], "recording 'fifo'"),
    (["report", "in/rep_fifo"], "models.json"),
])
def test_fifo_never_hangs_console_script(world, argv, needle):
    proc = subprocess.run([sys.executable, "-m", "designer.cli", *argv], cwd=world, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == EXIT_BAD_INPUT
    assert needle in proc.stderr and "FIFO" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


# ----------------------------------------------------------------------------------------
# internal errors, numeric overflow, signals
# ----------------------------------------------------------------------------------------
def _identify_raising(monkeypatch, exc):
    import identification.io

    def boom(*a, **k):
        if callable(exc):
            exc()
        raise exc

    monkeypatch.setattr(identification.io, "identify_recordings", boom)


def test_internal_error_has_its_own_code_and_says_how_to_get_the_traceback(tmp_path, capsys, monkeypatch):
    _identify_raising(monkeypatch, KeyError("oops\nsecond line"))
    code = main(["identify", str(REC), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_INTERNAL == 3
    assert err == ["designer: internal error (a bug in designer): KeyError: 'oops\\nsecond line'; "
                   "rerun with --debug for the traceback and report it"]
    assert list(tmp_path.iterdir()) == []  # the staging folder is gone


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    _identify_raising(monkeypatch, ZeroDivisionError("x"))
    assert main(["--debug", "identify", str(REC), "--out", str(tmp_path / "o")]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err
    last = err.strip().splitlines()[-1]
    assert last == "designer: internal error (a bug in designer): ZeroDivisionError: x"


@pytest.mark.parametrize("exc", [OverflowError("int too large to convert to float"),
                                 FloatingPointError("overflow encountered in multiply")])
def test_numeric_overflow_from_the_input_is_exit_2_naming_it(tmp_path, capsys, monkeypatch, exc):
    _identify_raising(monkeypatch, exc)
    code = main(["identify", str(REC), "--out", str(tmp_path / "o")])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT
    assert line.startswith("designer: error: recording 'symmetric.csv' (or the options --dt, --prewarp, "
                           "--na/--nb/--nk): numeric overflow during identification (")
    assert type(exc).__name__ in line and "expected values of a usable scale" in line
    assert list(tmp_path.iterdir()) == []


def test_numeric_overflow_in_the_design_names_the_config(tmp_path, capsys, monkeypatch):
    import designer.pipeline

    def boom(*a, **k):
        return np.float64(1e300) * np.float64(1e300)  # a real numpy overflow, raised below

    monkeypatch.setattr(designer.pipeline, "run_design", lambda *a, **k: _raise_np(boom))
    for f in ("symmetric.csv",):
        shutil.copy(PLATFORM_DATA / f, tmp_path / f)
    (tmp_path / "c.toml").write_text('[[recordings]]\npath = "symmetric.csv"\n')
    code = main(["design", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"), "--quiet"])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT
    assert "config 'c.toml' (or its recordings): numeric overflow during the design run" in line
    assert not (tmp_path / "o").exists()


def _raise_np(fn):
    with np.errstate(over="raise"):
        return fn()


def test_numeric_input_context():
    with pytest.raises(NumericInputError, match=r"^config 'x.toml': numeric overflow during scaling "
                       r"\(FloatingPointError: overflow encountered in (scalar )?multiply\)"):
        with numeric_input("scaling", "config 'x.toml'", numpy_overflow=True):
            np.float64(1e300) * np.float64(1e300)  # noqa: B018
    with pytest.raises(NumericInputError, match=r"^recording 'r.csv': numeric overflow during fit "
                       r"\(OverflowError: int too large to convert to float\)"):
        with numeric_input("fit", "recording 'r.csv'"):
            float(10**400)
    assert issubclass(NumericInputError, ConfigError)


@pytest.mark.parametrize(("exc", "code", "text"), [
    (KeyboardInterrupt, 130, "designer: interrupted; the output folder is unchanged"),
    (lambda: os.kill(os.getpid(), signal.SIGTERM), 143,
     "designer: terminated (SIGTERM); the output folder is unchanged"),
])
def test_interrupt_and_sigterm_leave_the_folder_unchanged(tmp_path, capsys, monkeypatch, exc, code, text):
    prev = tmp_path / "o"
    assert main(["identify", str(REC), "--na", "2", "--nb", "2", "--nk", "0", "--out", str(prev)]) == 0
    capsys.readouterr()
    before = _snapshot(tmp_path)
    _identify_raising(monkeypatch, exc)
    assert main(["identify", str(REC), "--out", str(prev)]) == code
    assert capsys.readouterr().err.strip().splitlines() == [text]
    assert _snapshot(tmp_path) == before
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # restored


def test_design_failure_stays_exit_1(tmp_path, capsys):
    code = main(["synthesize", str(REPO / "data" / "plants" / "thesis_appendix_c_raw.json"),
                 "--out", str(tmp_path / "o")])
    assert code == EXIT_DESIGN_FAILED
    rundir.verify_run_folder(tmp_path / "o")  # written, honestly marked


def test_exit_code_table():
    assert {EXIT_OK, EXIT_DESIGN_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL} == {0, 1, 2, 3}
    assert set(cli.EXIT_CODES) == {0, 1, 2, 3, 130, 143}


# ----------------------------------------------------------------------------------------
# the safe JSON reader
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "match"), [
    (_deep(MAX_JSON_DEPTH + 2), "nested deeper than"),
    (_deep(MAX_JSON_DEPTH), None),  # the limit itself is fine
    ('{"a": [1, {"b": ' + "1" * (MAX_INT_DIGITS + 1) + "}]}", r"key 'a\[1\].b': an integer of 31 digits"),
    ('{"a": -' + "1" * MAX_INT_DIGITS + "}", None),
    ('{"a": -Infinity}', None),  # what Python's json.dump writes: read, the consumer checks it
    ('{"a": 1e309}', "outside the range"),
    ('{"a": 1e-400}', None),  # underflow to 0.0 is harmless
    ('{"a": 1.' + "5" * 200 + "}", "a number literal of 202 characters"),
    ('{"\\udfff": 1}', "unpaired UTF-16 surrogate"),
    ('{"a": "\\ud83d\\ude00"}', None),  # a proper pair is an emoji
    ('{"a": 1} x', "not valid JSON"),
])
def test_loads_json_limits(text, match):
    if match is None:
        loads_json(text, label="'t.json'")
    else:
        with pytest.raises(ConfigError, match=r"^'t.json': .*" + match):
            loads_json(text, label="'t.json'")


def test_nonfinite_literals_can_be_refused():
    with pytest.raises(ConfigError, match=r"^'t.json': key 'a\[1\]': NaN is not a JSON number; expected a "
                       "finite number"):
        loads_json('{"a": [1, NaN]}', label="'t.json'", allow_nonfinite=False)


def test_read_json_roundtrips_real_artifacts():
    doc = read_json(PLANT)
    assert doc == json.loads(PLANT.read_text())
