"""The output folder of a run, replaced as one unit.

Every artifact-writing command writes its complete set of files into a *staging folder*
beside the output folder (same parent, so renames are atomic) and then swaps it in with one
atomic operation; the previous run's folder is kept until that swap and removed after it. A
reader of ``OUT/`` therefore always sees either the whole previous set or the whole new set,
never a mixture, whatever happens to the process (SIGKILL, power loss after the fsyncs).

Layout in the parent folder of ``OUT``::

    OUT/                                    the current run (owned by designer)
        .designer-run.json                  run marker: run id, command, files + sha256
        models.json, gains.json, …          the artifacts listed in the marker
    .OUT.designer-staging-<pid>-<token>/    a run in progress (or a killed run's leftover)
        .designer-staging.json              staging marker: owning pid, its start time, host
    .OUT.designer-previous/                 only with the two-rename fallback, for an instant

The swap (:meth:`RunFolder.commit`):

1. the manifest ``.designer-run.json`` is written into the staging folder (all files fsynced);
2. the staging marker is removed (the folder is now a complete run);
3. Linux (glibc >= 2.28, a filesystem that supports it): ``renameat2(staging, OUT,
   RENAME_EXCHANGE)`` exchanges the two folders in one step; the old run, now at the staging
   name, is removed. Elsewhere: ``OUT → .OUT.designer-previous``, ``staging → OUT``, remove
   ``.designer-previous``; the next run applies the recovery rule: *if OUT is missing and
   .OUT.designer-previous exists, rename it back; if both exist, remove the previous one.*

The next run (:meth:`RunFolder.begin`) removes staging folders of this output folder whose
owning process is gone (name pattern + staging marker with pid and process start time; a live
run's staging folder is never touched).

The output folder belongs to the tool: an existing folder is replaced only if it is empty or
holds nothing but a previous run (the files its marker lists, or — for folders written before
the marker existed — nothing but artifact names). Anything else is refused with
:class:`OutputFolderError` (exit 2) before any computation, so ``--out .`` in a project folder
never swaps the project away.

Every problem of the output folder (parent not writable, read-only filesystem, the path is a
file or a dangling link, not enough free space, the current folder) is found by
:meth:`RunFolder.begin`, which the CLI calls before the computation starts.

Fault injection (tests): ``DESIGNER_FAULT_AT=<step>[:<n>]`` SIGKILLs the process at the n-th
(default first) time it reaches ``<step>`` (one of :data:`FAULT_STEPS`);
``DESIGNER_RUNDIR_FALLBACK=1`` forces the two-rename fallback.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import datetime as _dt
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import socket
import stat
import sys
from pathlib import Path

from identification.errors import ConfigError

__all__ = [
    "RunFolder",
    "OutputFolderError",
    "write_file_atomic",
    "prepare_rerender",
    "verify_run_folder",
    "read_marker",
    "fault_point",
    "exchange_supported",
    "MARKER",
    "STAGING_MARKER",
    "ARTIFACT_NAMES",
    "FAULT_ENV",
    "FALLBACK_ENV",
    "FAULT_STEPS",
    "DEFAULT_REQUIRED_BYTES",
]

#: Run marker / manifest inside a run folder.
MARKER = ".designer-run.json"
#: Staging marker inside a staging folder (owning process).
STAGING_MARKER = ".designer-staging.json"
#: Every file name a designer command writes into a run folder.
ARTIFACT_NAMES = frozenset({"models.json", "synthesis.json", "gains.json", "validation.json",
                            "sweep.json", "report.html"})
#: Order in which a run's files are listed (data flow order; others follow by name).
_ORDER = ("models.json", "synthesis.json", "gains.json", "validation.json", "sweep.json", "report.html")
#: Files that may be re-rendered inside an existing run (``designer report DIR``): the
#: manifest lists them without a checksum.
DERIVED_NAMES = frozenset({"report.html"})
#: Free space required by default (bytes); callers pass an estimate for their command.
DEFAULT_REQUIRED_BYTES = 16 * 1024 * 1024

FAULT_ENV = "DESIGNER_FAULT_AT"
FALLBACK_ENV = "DESIGNER_RUNDIR_FALLBACK"
#: Named steps where ``DESIGNER_FAULT_AT`` can kill the process (in the order a run meets them).
FAULT_STEPS = (
    "staging-created",   # staging folder and its marker exist, nothing else
    "file-tmp",          # a file's temporary copy is written, not yet renamed into place
    "file-renamed",      # a file was renamed into place (staging or, for report, the run)
    "manifest-written",  # the complete set and its manifest are in the staging folder
    "unmarked",          # the staging marker is gone: the staging folder is a complete run
    "exchanged",         # new run at OUT, old run at the staging name (exchange path)
    "old-removing",      # the old run is partly removed
    "previous-moved",    # fallback: OUT renamed to .OUT.designer-previous, OUT missing
    "new-moved",         # fallback: staging renamed to OUT, previous not yet removed
    "committed",         # all done
)

_MARKER_MAX_BYTES = 4 * 1024 * 1024
_TOOL = "robust-designer"
_STAGING_RE = re.compile(r"^\.(?P<base>.+)\.designer-staging-(?P<pid>\d+)-(?P<token>[0-9a-f]{8})$")
_TMP_RE = re.compile(r"^\.(?P<name>.+)\.designer-tmp-(?P<pid>\d+)-(?P<token>[0-9a-f]{8})$")
#: Temporary files and staging folders of designer versions before the run folder existed.
_LEGACY_TMP_RE = re.compile(r"^\.(?P<name>.+)\.[^.]+\.tmp$")
_LEGACY_STAGING_RE = re.compile(r"^\.designer-staging-.+$")


#: errno values that can only come from writing (a full disk, a quota, a file too large)
_WRITE_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG") if hasattr(errno, n))


class OutputFolderError(ConfigError):
    """The output folder cannot be used (CLI exit 2); the message names it and says why."""


# ----------------------------------------------------------------------------------------
# fault injection
# ----------------------------------------------------------------------------------------
_fault_counts: dict[str, int] = {}


def fault_point(step: str) -> None:
    """Kill the process with SIGKILL here if ``DESIGNER_FAULT_AT`` names ``step`` (tests only).

    ``DESIGNER_FAULT_AT=file-renamed:3`` kills at the third time the step is reached.
    """
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    name, _, count = spec.partition(":")
    if name != step:
        return
    _fault_counts[step] = _fault_counts.get(step, 0) + 1
    if _fault_counts[step] == int(count or 1):
        sys.stdout.flush()
        sys.stderr.flush()
        kill = getattr(signal, "SIGKILL", None)
        if kill is None:  # pragma: no cover - Windows
            os._exit(137)
        os.kill(os.getpid(), kill)


# ----------------------------------------------------------------------------------------
# low-level file operations
# ----------------------------------------------------------------------------------------
def _token() -> str:
    return secrets.token_hex(4)


def _fsync_dir(path: Path) -> None:
    if os.name != "posix":  # pragma: no cover
        return
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_file_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    The temporary file is ``.<name>.designer-tmp-<pid>-<token>`` (so a killed writer's
    leftover can be recognized and removed); it is fsynced before the rename and the folder
    after it. Permissions follow the umask, as for a file created by ``open``.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = path.with_name(f".{path.name}.designer-tmp-{os.getpid()}-{_token()}")
    umask = os.umask(0)
    os.umask(umask)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~umask)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        fault_point("file-tmp")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    fault_point("file-renamed")
    return path


_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_renameat2 = None
_renameat2_checked = False


def _libc_renameat2():
    global _renameat2, _renameat2_checked
    if not _renameat2_checked:
        _renameat2_checked = True
        if sys.platform.startswith("linux"):
            try:
                libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
                fn = libc.renameat2  # glibc >= 2.28
            except (OSError, AttributeError):
                fn = None
            if fn is not None:
                fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                               ctypes.c_uint]
                fn.restype = ctypes.c_int
                _renameat2 = fn
    return _renameat2


class _Unsupported(Exception):
    pass


def _rename2(src: Path, dst: Path, flags: int) -> None:
    """``renameat2(src, dst, flags)``; :class:`_Unsupported` where not available."""
    if os.environ.get(FALLBACK_ENV):
        raise _Unsupported
    fn = _libc_renameat2()
    if fn is None:
        raise _Unsupported
    rc = fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags)
    if rc != 0:
        err = ctypes.get_errno()
        if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise _Unsupported
        raise OSError(err, os.strerror(err), str(src), None, str(dst))


def exchange_supported(folder: str | os.PathLike) -> bool:
    """True if ``renameat2(RENAME_EXCHANGE)`` works for folders inside ``folder``."""
    folder = Path(folder)
    a = folder / f".designer-xchg-probe-{os.getpid()}-{_token()}"
    b = folder / f".designer-xchg-probe-{os.getpid()}-{_token()}"
    try:
        a.mkdir()
        b.mkdir()
        _rename2(a, b, _RENAME_EXCHANGE)
        return True
    except (_Unsupported, OSError):
        return False
    finally:
        for p in (a, b):
            with contextlib.suppress(OSError):
                p.rmdir()


def _rmtree(path: Path, *, fault: str | None = None) -> None:
    """Remove a folder tree (files first, so a kill leaves a recognizable partial folder)."""
    if fault is not None:
        try:
            entries = sorted(os.scandir(path), key=lambda e: e.name)
        except OSError:
            entries = []
        for i, e in enumerate(entries):
            if e.is_file(follow_symlinks=False):
                with contextlib.suppress(OSError):
                    os.unlink(e.path)
                if i == 0:
                    fault_point(fault)
    shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive ``flock`` on ``folder`` (serializes the swaps of concurrent runs)."""
    fd = None
    try:
        import fcntl

        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        fcntl.flock(fd, fcntl.LOCK_EX)
    except (ImportError, OSError):
        if fd is not None:
            os.close(fd)
        fd = None
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)  # closing releases the lock


# ----------------------------------------------------------------------------------------
# processes
# ----------------------------------------------------------------------------------------
def _proc_start(pid: int) -> int | None:
    """Start time of process ``pid`` (clock ticks since boot, Linux), None if unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            text = fh.read().decode("ascii", "replace")
    except OSError:
        return None
    try:
        fields = text[text.rindex(")") + 2:].split()
        return int(fields[19])  # field 22 of stat(5); fields[0] is field 3 (state)
    except (ValueError, IndexError):
        return None


def _proc_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            text = fh.read().decode("ascii", "replace")
        return text[text.rindex(")") + 2:].split()[0] in ("Z", "X")
    except (OSError, ValueError, IndexError):
        return False


#: Age (s) after which a staging folder is taken as abandoned where liveness cannot be checked.
STALE_AGE_S = 7 * 24 * 3600


def _alive(pid: int, start: int | None) -> bool | None:
    """Whether the process that created a staging folder may still be running (None: unknown)."""
    if pid <= 0:
        return False
    if pid == os.getpid():
        return start is None or start == _proc_start(pid)
    if os.name != "posix":  # pragma: no cover - os.kill(pid, 0) would terminate it on Windows
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # exists, another user's
    except OSError:
        return True
    if _proc_zombie(pid):
        return False
    if start is not None:
        now = _proc_start(pid)
        if now is not None and now != start:
            return False  # the pid was reused by another process
    return True


# ----------------------------------------------------------------------------------------
# markers and ownership
# ----------------------------------------------------------------------------------------
def _read_json_small(path: Path) -> dict | None:
    try:
        st = os.lstat(path)
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MARKER_MAX_BYTES:
            return None
        with open(path, "rb") as fh:
            doc = json.loads(fh.read(_MARKER_MAX_BYTES + 1).decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return doc if isinstance(doc, dict) else None


def read_marker(folder: str | os.PathLike) -> dict | None:
    """The run marker of ``folder`` (a dict), or None if it has no valid one."""
    doc = _read_json_small(Path(folder) / MARKER)
    if doc is None or doc.get("tool") != _TOOL or not isinstance(doc.get("files"), dict):
        return None
    derived = doc.get("derived") or []
    if not isinstance(derived, list):
        return None
    if not all(_plain_name(k) for k in [*doc["files"], *derived]):
        return None  # a marker naming paths outside its folder is not one designer wrote
    return doc


def _plain_name(name) -> bool:
    return (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name
            and "\\" not in name and "\0" not in name)


def _legacy_json_artifact(path: Path) -> bool:
    """A JSON artifact written by a designer version without run markers."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
    except OSError:
        return False
    return head.lstrip().startswith(b"{") and b'"schema_version"' in head


def _foreign_entries(folder: Path) -> list[str]:
    """Names in ``folder`` that designer did not write (empty list: the folder is ours)."""
    names = sorted(os.listdir(folder))
    if not names:
        return []
    marker = read_marker(folder)
    if marker is not None:
        allowed = {MARKER} | set(marker["files"]) | set(marker.get("derived") or ()) | DERIVED_NAMES
        out = []
        for n in names:
            m = _TMP_RE.match(n)
            if n in allowed or (m and m["name"] in allowed):
                continue
            out.append(n)
        return out
    # no marker: a run folder of a designer version before run markers, or a user's folder
    out, json_ok = [], False
    for n in names:
        p = folder / n
        if n in ARTIFACT_NAMES and p.is_file() and not p.is_symlink():
            json_ok = json_ok or (n.endswith(".json") and _legacy_json_artifact(p))
            continue
        m = _LEGACY_TMP_RE.match(n) or _TMP_RE.match(n)
        if (m and m["name"] in ARTIFACT_NAMES) or (_LEGACY_STAGING_RE.match(n) and p.is_dir()):
            continue
        out.append(n)
    if not out and not json_ok:
        return [n for n in names if n in ARTIFACT_NAMES] or names
    return out


def _describe(names: list[str], limit: int = 4) -> str:
    shown = ", ".join(f"'{n}'" for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _base(name: str) -> str:
    if len(name) <= 180:
        return name
    return name[:160] + "-" + hashlib.sha1(name.encode("utf-8", "surrogateescape")).hexdigest()[:8]


def _kind(mode: int) -> str:
    return ("a directory" if stat.S_ISDIR(mode) else "a regular file" if stat.S_ISREG(mode)
            else "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device" if (stat.S_ISCHR(mode) or stat.S_ISBLK(mode)) else "a special file")


def _fmt_bytes(n: float) -> str:
    for unit in ("bytes", "KB", "MB", "GB", "TB"):
        if n < 1024 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TB"  # pragma: no cover


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ----------------------------------------------------------------------------------------
# the run folder
# ----------------------------------------------------------------------------------------
class RunFolder:
    """One run's output folder, written as a staging folder and swapped in as one unit.

    Parameters
    ----------
    out : str or os.PathLike
        The output folder (``--out DIR``). A symbolic link to a folder is followed (the
        folder it names is replaced; the link keeps pointing at the new run).
    command : str
        The command writing the run (``"identify"``, ``"design"``, …), recorded in the marker.
    required_bytes : int
        Free space the run needs on the output folder's filesystem (an estimate, bytes).

    Use as a context manager, or call :meth:`begin` then :meth:`commit` (and :meth:`abort`
    on failure)::

        run = RunFolder(args.out, command="identify").begin()   # all folder checks: exit 2
        with run:                                                # abort() on any exception
            ... compute ...
            write_artifact(run.file("models.json"), doc, "models")
            written = run.commit()
    """

    def __init__(self, out: str | os.PathLike, *, command: str,
                 required_bytes: int = DEFAULT_REQUIRED_BYTES):
        self.out = Path(out)
        self.command = str(command)
        self.required_bytes = int(required_bytes)
        self.label = f"output folder '{self.out}'"
        self.target: Path | None = None   # the real folder replaced (symlinks resolved)
        self.staging: Path | None = None
        self.committed = False
        self.run_id: str | None = None
        self._created_parents: list[Path] = []

    # ------------------------------------------------------------------ checks
    def _fail(self, what: str) -> OutputFolderError:
        return OutputFolderError(f"{self.label}: {what}")

    def check(self) -> Path:
        """All checks of the output folder that write nothing; return the real target path.

        Raises
        ------
        OutputFolderError
            The path is a file / FIFO / device / dangling link, an ancestor is not a folder,
            the folder holds files designer did not write, it is (or holds) the current
            folder, its parent is not writable or on a read-only filesystem, or there is less
            free space than ``required_bytes``.
        """
        out = self.out
        if str(out) == "":
            raise self._fail("expected a folder name, got an empty string")
        try:
            lst = os.lstat(out)
        except (FileNotFoundError, NotADirectoryError):
            lst = None  # a missing ancestor or a file as ancestor: reported below
        except OSError as exc:
            raise self._fail(f"cannot be accessed ({exc.strerror})") from None
        if lst is not None and stat.S_ISLNK(lst.st_mode):
            try:
                os.stat(out)
            except FileNotFoundError:
                raise self._fail(f"is a dangling symbolic link (-> {os.readlink(out)}); expected a "
                                 "folder or a new name") from None
            except OSError as exc:
                raise self._fail(f"cannot be accessed ({exc.strerror})") from None
        target = Path(os.path.realpath(out))
        if target.parent == target:
            raise self._fail("is the root of the filesystem; choose a new or empty folder")
        try:
            st = os.stat(target)
        except (FileNotFoundError, NotADirectoryError):
            st = None
        except OSError as exc:
            raise self._fail(f"cannot be accessed ({exc.strerror})") from None
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise self._fail(f"expected a folder, got {_kind(st.st_mode)}")
        if st is not None and os.path.ismount(target):
            raise self._fail("is a mount point, which cannot be replaced by a rename; designer "
                             "replaces the output folder as a whole: use a subfolder of it, e.g. "
                             f"--out {self.out / 'run'}")
        cwd = Path(os.path.realpath(os.getcwd()))
        if cwd == target or target in cwd.parents:
            raise self._fail("is the current folder or holds it; designer replaces the output "
                             "folder as a whole on every run: choose a new or empty subfolder, "
                             "e.g. --out run")
        # nearest existing ancestor: must be a writable folder on a writable filesystem
        anc = target.parent
        while True:
            try:
                ast = os.stat(anc)
                break
            except (FileNotFoundError, NotADirectoryError):
                anc = anc.parent
            except OSError as exc:
                raise self._fail(f"its parent '{anc}' cannot be accessed ({exc.strerror})") from None
        if not stat.S_ISDIR(ast.st_mode):
            raise self._fail(f"its parent '{anc}' is {_kind(ast.st_mode)}, expected a folder")
        if hasattr(os, "statvfs"):
            try:
                if os.statvfs(anc).f_flag & getattr(os, "ST_RDONLY", 1):
                    raise self._fail(f"its parent '{anc}' is on a read-only file system; expected "
                                     "a writable location")
            except OSError:
                pass
        if not os.access(anc, os.W_OK | os.X_OK):
            raise self._fail(f"its parent '{anc}' is not writable (permission denied); designer "
                             "writes the new run beside the output folder and swaps it in")
        if st is not None:
            try:
                foreign = _foreign_entries(target)
            except OSError as exc:
                raise self._fail(f"cannot be listed ({exc.strerror})") from None
            if foreign:
                raise self._fail(f"holds files that designer did not write ({_describe(foreign)}); "
                                 "choose an empty or new folder")
        try:
            free = shutil.disk_usage(anc).free
        except OSError:
            free = None
        if free is not None and free < self.required_bytes:
            raise self._fail(f"only {_fmt_bytes(free)} free on its filesystem, the run needs about "
                             f"{_fmt_bytes(self.required_bytes)}; expected a location with free space")
        return target

    # ------------------------------------------------------------------ begin
    def begin(self) -> RunFolder:
        """Check the output folder, repair / clean after killed runs, create the staging folder.

        Nothing visible changes in the output folder. Raises :class:`OutputFolderError`.
        """
        if self.staging is not None:
            return self
        target = self.target = self.check()
        parent = target.parent
        # recovery of an interrupted two-rename swap (then the checks again: it may have
        # brought the output folder back)
        try:
            if parent.is_dir():
                with _locked(parent):
                    self._recover(target)
        except OSError as exc:
            raise self._fail(f"cannot restore the previous run from '{self._previous(target)}' "
                             f"({exc.strerror or exc})") from None
        target = self.target = self.check()
        try:
            self._make_parents(parent)
            with _locked(parent):
                self._recover(target)
                self._clean_stale(target)
                self.staging = parent / f".{_base(target.name)}.designer-staging-{os.getpid()}-{_token()}"
                os.mkdir(self.staging)
                info = {"tool": _TOOL, "pid": os.getpid(), "start_time": _proc_start(os.getpid()),
                        "host": socket.gethostname(), "out": str(target), "command": self.command,
                        "created": _now()}
                write_file_atomic(self.staging / STAGING_MARKER, json.dumps(info) + "\n")
        except OSError as exc:
            self.abort()
            raise self._fail(f"cannot create the run's staging folder in '{parent}' "
                             f"({exc.strerror or exc}); expected a writable location") from None
        fault_point("staging-created")
        return self

    def _make_parents(self, parent: Path) -> None:
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        for p in reversed(missing):
            os.mkdir(p)
            self._created_parents.append(p)

    @staticmethod
    def _previous(target: Path) -> Path:
        return target.parent / f".{_base(target.name)}.designer-previous"

    def _recover(self, target: Path) -> None:
        """Apply the fallback's recovery rule to an interrupted two-rename swap."""
        prev = self._previous(target)
        if not prev.is_dir() or prev.is_symlink():
            return
        if _foreign_entries(prev):  # never a user's folder, whatever its name
            return
        if not os.path.lexists(target):
            os.rename(prev, target)  # killed between OUT → previous and staging → OUT
            _fsync_dir(target.parent)
        else:
            _rmtree(prev)  # killed after the new run was in place

    def _clean_stale(self, target: Path) -> None:
        """Remove staging folders of killed runs of this output folder."""
        base = _base(target.name)
        for e in os.scandir(target.parent):
            m = _STAGING_RE.match(e.name)
            if not m or m["base"] != base or not e.is_dir(follow_symlinks=False):
                continue
            info = _read_json_small(Path(e.path) / STAGING_MARKER) or {}
            pid = info.get("pid") if isinstance(info.get("pid"), int) else int(m["pid"])
            start = info.get("start_time") if isinstance(info.get("start_time"), int) else None
            host = info.get("host")
            if isinstance(host, str) and host != socket.gethostname():
                continue  # another machine's run (shared filesystem): not ours to judge
            alive = _alive(pid, start)
            if alive is None:  # cannot tell: only very old folders are taken as abandoned
                with contextlib.suppress(OSError):
                    alive = _now_s() - e.stat(follow_symlinks=False).st_mtime < STALE_AGE_S
            if alive is False:
                _rmtree(Path(e.path))

    # ------------------------------------------------------------------ writing
    @property
    def path(self) -> Path:
        """The staging folder: write the run's files here (see :meth:`file`)."""
        if self.staging is None:
            raise RuntimeError("RunFolder.begin() was not called")
        return self.staging

    def file(self, name: str) -> Path:
        """Path of file ``name`` (a plain file name) inside the staging folder."""
        if not name or "/" in name or "\\" in name or name in (".", "..") or name in (MARKER, STAGING_MARKER):
            raise ValueError(f"not a run file name: {name!r}")
        return self.path / name

    def final(self, name: str) -> Path:
        """Where file ``name`` will be after the commit (under the user's ``--out`` path)."""
        return self.out / name

    # ------------------------------------------------------------------ commit
    def commit(self, *, derived: tuple[str, ...] = tuple(DERIVED_NAMES)) -> list[Path]:
        """Write the manifest and swap the staging folder in; return the final file paths.

        ``derived`` names files that may later be re-rendered inside the run (listed in the
        manifest without a checksum).

        Raises
        ------
        OutputFolderError
            The output folder changed since :meth:`begin` and now holds files designer did
            not write, or the swap failed (the previous run is then untouched).
        """
        staging = self.path
        if self.committed:
            raise RuntimeError("RunFolder already committed")
        target = self.target
        assert target is not None
        files, derived_present = {}, []
        for e in sorted(os.scandir(staging), key=lambda e: e.name):
            if e.name == STAGING_MARKER:
                continue
            if _TMP_RE.match(e.name):
                raise RuntimeError(f"unfinished temporary file in the staging folder: {e.name}")
            if not e.is_file(follow_symlinks=False):
                raise RuntimeError(f"run folders hold plain files only, got {e.name!r}")
            if e.name in derived:
                derived_present.append(e.name)
                continue
            files[e.name] = {"sha256": _sha256(Path(e.path)), "bytes": e.stat().st_size}
        from designer import __version__

        self.run_id = secrets.token_hex(16)
        manifest = {"tool": _TOOL, "tool_version": __version__, "run_id": self.run_id,
                    "command": self.command, "created": _now(), "files": files,
                    "derived": derived_present}
        try:
            write_file_atomic(staging / MARKER, json.dumps(manifest, indent=1) + "\n")
            _fsync_dir(staging)
            fault_point("manifest-written")
            with _locked(target.parent):
                self._swap(staging, target)
        except OSError as exc:
            self.abort()
            raise self._fail(f"the new run could not be moved into place ({exc.strerror or exc}); "
                             "the previous run is unchanged") from None
        except BaseException:
            self.abort()  # only the staging folder: after the swap it is None
            raise
        self.committed = True
        self._created_parents.clear()
        fault_point("committed")
        names = sorted([*files, *derived_present],
                       key=lambda n: (_ORDER.index(n) if n in _ORDER else len(_ORDER), n))
        return [self.final(n) for n in names]

    def _swap(self, staging: Path, target: Path) -> None:
        if os.path.lexists(target):
            if not target.is_dir() or target.is_symlink():
                raise self._fail(f"expected a folder, got {_kind(os.lstat(target).st_mode)} "
                                 "(it changed during the run)")
            foreign = _foreign_entries(target)
            if foreign:
                raise self._fail(f"holds files that designer did not write ({_describe(foreign)}), "
                                 "added during the run; choose an empty or new folder")
        os.unlink(staging / STAGING_MARKER)
        _fsync_dir(staging)
        fault_point("unmarked")
        if not os.path.lexists(target):
            try:
                _rename2(staging, target, _RENAME_NOREPLACE)
            except _Unsupported:
                os.rename(staging, target)
            _fsync_dir(target.parent)
            self.staging = None
            return
        try:
            _rename2(staging, target, _RENAME_EXCHANGE)
        except _Unsupported:
            prev = self._previous(target)
            if os.path.lexists(prev):
                _rmtree(prev)
            os.rename(target, prev)
            _fsync_dir(target.parent)
            fault_point("previous-moved")
            try:
                os.rename(staging, target)
            except OSError:
                os.rename(prev, target)  # put the previous run back before reporting
                raise
            _fsync_dir(target.parent)
            fault_point("new-moved")
            self.staging = None
            _rmtree(prev, fault="old-removing")
            return
        _fsync_dir(target.parent)
        fault_point("exchanged")
        old, self.staging = staging, None
        _rmtree(old, fault="old-removing")

    # ------------------------------------------------------------------ abort
    def abort(self) -> None:
        """Remove the staging folder (and parents this run created); the output is unchanged."""
        if self.staging is not None and not self.committed:
            _rmtree(self.staging)
        self.staging = None
        for p in reversed(self._created_parents):
            with contextlib.suppress(OSError):
                p.rmdir()  # only if still empty
        self._created_parents.clear()

    def __enter__(self) -> RunFolder:
        return self.begin()

    def __exit__(self, exc_type, exc, tb):
        if not self.committed:
            staging = self.staging
            self.abort()
            if isinstance(exc, OSError) and staging is not None and (
                    exc.errno in _WRITE_ERRNOS or str(staging) in str(exc.filename or "")):
                raise self._fail(f"cannot write the run's files ({exc.strerror or exc}); "
                                 "the previous run is unchanged") from exc
        return False


def _now_s() -> float:
    import time

    return time.time()


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------------
# re-rendering inside a run, verification
# ----------------------------------------------------------------------------------------
def prepare_rerender(run_dir: str | os.PathLike, name: str, *,
                     required_bytes: int = DEFAULT_REQUIRED_BYTES) -> Path:
    """Check that ``run_dir/name`` can be replaced in place (``designer report DIR``).

    The file is replaced alone (one atomic rename, :func:`write_file_atomic`): it is derived
    from the run's other files, so the folder stays one consistent set. Temporary files of
    killed re-renders are removed. Returns ``run_dir`` as a Path.

    Raises
    ------
    OutputFolderError
        ``run_dir`` is not a folder, not writable, on a read-only filesystem, short of space,
        or ``name`` exists and is not a regular file.
    """
    d = Path(run_dir)
    label = f"run folder '{d}'"
    try:
        st = os.stat(d)
    except FileNotFoundError:
        if os.path.islink(d):
            raise OutputFolderError(f"{label}: is a dangling symbolic link (-> {os.readlink(d)})") from None
        raise OutputFolderError(f"{label}: no such folder; expected a folder written by designer") from None
    except OSError as exc:
        raise OutputFolderError(f"{label}: cannot be accessed ({exc.strerror})") from None
    if not stat.S_ISDIR(st.st_mode):
        raise OutputFolderError(f"{label}: expected a folder with artifacts, got {_kind(st.st_mode)}")
    p = d / name
    if os.path.lexists(p):
        lst = os.lstat(p)
        if not stat.S_ISREG(lst.st_mode):
            got = "a symbolic link" if stat.S_ISLNK(lst.st_mode) else _kind(lst.st_mode)
            raise OutputFolderError(f"'{p}': expected a regular file (designer replaces it), got {got}")
    if hasattr(os, "statvfs"):
        with contextlib.suppress(OSError):
            if os.statvfs(d).f_flag & getattr(os, "ST_RDONLY", 1):
                raise OutputFolderError(f"{label}: is on a read-only file system; expected a writable folder")
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{label}: is not writable (permission denied)")
    with contextlib.suppress(OSError):
        free = shutil.disk_usage(d).free
        if free < required_bytes:
            raise OutputFolderError(f"{label}: only {_fmt_bytes(free)} free on its filesystem, "
                                    f"rendering needs about {_fmt_bytes(required_bytes)}")
    with contextlib.suppress(OSError):
        for e in os.scandir(d):
            m = _TMP_RE.match(e.name)
            if m and e.is_file(follow_symlinks=False) and _alive(int(m["pid"]), None) is False:
                with contextlib.suppress(OSError):
                    os.unlink(e.path)
    return d


def verify_run_folder(folder: str | os.PathLike) -> dict:
    """Check that ``folder`` holds exactly one complete run; return its marker.

    Every file the marker lists exists with the recorded size and sha256, derived files it
    lists exist, and nothing else is in the folder.

    Raises
    ------
    OutputFolderError
        Naming the first inconsistency.
    """
    d = Path(folder)
    marker = read_marker(d)
    if marker is None:
        raise OutputFolderError(f"run folder '{d}': no valid run marker {MARKER}")
    names = set(os.listdir(d))
    expected = {MARKER} | set(marker["files"]) | set(marker.get("derived") or ())
    extra = sorted(names - expected - DERIVED_NAMES)
    if extra:
        raise OutputFolderError(f"run folder '{d}': files not in its run ({_describe(extra)})")
    missing = sorted(expected - names)
    if missing:
        raise OutputFolderError(f"run folder '{d}': files of its run are missing ({_describe(missing)})")
    for name, info in marker["files"].items():
        p = d / name
        if not p.is_file() or p.stat().st_size != info.get("bytes") or _sha256(p) != info.get("sha256"):
            raise OutputFolderError(f"run folder '{d}': '{name}' does not match its run's checksum")
    return marker
