"""Small shared helpers: atomic output files, checks that an output can be written.

Temporary files of :func:`atomic_write` are named ``.<name>.aekit-<pid>-<random>.tmp`` beside
the output. A process killed before its rename (``kill -9``, power loss) leaves one behind; the
next :func:`atomic_write` into that folder removes every such file whose process is gone (no
process with that pid, or one started after the file was last written: a reused pid).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from aekit.errors import OutputError

__all__ = ["atomic_write", "check_writable", "clean_stale_temp_files", "sha256_file"]

_TMP = re.compile(r"^\..+\.aekit-(\d+)-[^.]+\.tmp$")


def _pid_started(pid: int) -> float | None:
    """Start time (epoch s) of process ``pid``; None if there is none."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass  # it exists, owned by someone else
    try:
        return os.stat(f"/proc/{pid}").st_ctime
    except OSError:
        return 0.0  # alive, start unknown: treat as older than any file


def clean_stale_temp_files(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of :func:`atomic_write` in ``folder`` whose writer is gone.

    Returns
    -------
    list of Path
        The files removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / ".out.csv.aekit-999999999-abc.tmp").write_text("half")  # no such pid
    >>> [p.name for p in clean_stale_temp_files(d)]
    ['.out.csv.aekit-999999999-abc.tmp']
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        m = _TMP.match(e.name)
        if not m:
            continue
        pid = int(m.group(1))
        if pid == os.getpid():
            continue
        try:
            mtime = e.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        started = _pid_started(pid)
        if started is None or started > mtime + 1.0:
            with contextlib.suppress(OSError):
                os.unlink(e.path)
                removed.append(Path(e.path))
    return removed


def _first_existing(path: Path) -> tuple[Path, list[Path]]:
    """The nearest existing ancestor of ``path`` (or itself) and the missing folders below it."""
    missing = []
    p = path
    while not os.path.lexists(p):
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    return p, missing[::-1]


def check_writable(path: str | os.PathLike, *, folder: bool = False) -> list[Path]:
    """Check that ``path`` can be written (a file, or a ``folder`` to write files into).

    Nothing is created: the nearest existing folder is probed with a temporary file, which is
    removed at once, so a read-only folder (or file system), a parent that is a file, or an
    existing output of the wrong kind is found before any work is done.

    Returns
    -------
    list of Path
        The folders above ``path`` that do not exist yet and that writing will create.

    Raises
    ------
    OutputError
        If the output cannot be written, saying why.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> check_writable(d / "new" / "out.csv") == [d / "new"]
    True
    >>> _ = (d / "f").write_text("x")
    >>> check_writable(d / "f" / "out.csv")
    Traceback (most recent call last):
    ...
    aekit.errors.OutputError: cannot write .../f/out.csv: .../f is a file, not a folder
    """
    p = Path(path)
    base, missing = _first_existing(p)
    if base == p and not missing:  # the output exists
        if folder and not p.is_dir():
            raise OutputError(p, "exists and is not a folder")
        if not folder and p.is_dir():
            raise OutputError(p, "is a folder, not a file")
        target_dir = p if folder else p.parent
    else:
        if not base.is_dir():
            raise OutputError(p, f"{base} is a file, not a folder")
        target_dir = base
    try:
        fd, probe = tempfile.mkstemp(prefix=".aekit-probe-", dir=target_dir)
    except OSError as exc:
        raise OutputError(p, f"folder {target_dir} is not writable "
                             f"({exc.strerror or type(exc).__name__})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    if not folder and base == p and not os.access(p, os.W_OK):
        raise OutputError(p, "the existing file is read-only")
    return [m for m in missing if m != p]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[Path]:
    """Write a file atomically: yield a temporary path beside ``path``, rename it on success.

    The temporary file is in the same folder (same file system), so the final ``os.replace`` is
    atomic: a reader sees the old file or the complete new one, never a partial one. On an error
    the temporary file is removed and the old file, if any, is left untouched. Stale temporary
    files of killed writers in that folder are removed first (:func:`clean_stale_temp_files`).

    Raises
    ------
    OutputError
        When the folder cannot be created or written (read-only, a parent is a file, disk full).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "out.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "out.txt").read_text()
    'hello'
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        base, _ = _first_existing(path.parent)
        why = f"{base} is a file, not a folder" if base.exists() and not base.is_dir() else \
            f"cannot create folder {path.parent} ({exc.strerror or type(exc).__name__})"
        raise OutputError(path, why) from None
    clean_stale_temp_files(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.aekit-{os.getpid()}-", suffix=".tmp",
                                   dir=path.parent)
    except OSError as exc:
        raise OutputError(path, f"folder {path.parent} is not writable "
                                f"({exc.strerror or type(exc).__name__})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
    try:
        yield tmp_path
        try:
            os.replace(tmp_path, path)
        except OSError as exc:
            raise OutputError(path, f"{exc.strerror or type(exc).__name__}") from None
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError) and exc.errno in (
                errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EDQUOT, errno.EFBIG):
            raise OutputError(path, exc.strerror or type(exc).__name__) from exc
        raise


def sha256_file(path: str | os.PathLike, block: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes, read in blocks (the one helper for datasets, run-folder
    manifests and batch parts).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x"
    >>> _ = p.write_bytes(b"abc")
    >>> sha256_file(p)[:16]
    'ba7816bf8f01cfea'
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            h.update(chunk)
    return h.hexdigest()
