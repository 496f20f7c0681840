"""Atomic file replacement with recognisable temporary files.

Every file pyjam writes in place of another (``pyjam.save``, a result
store's merge, a store's per-task journal entry) is first written under a
temporary name in the same directory and then renamed over the target with
:func:`os.replace` (atomic on POSIX file systems): a process killed at any
moment leaves either the old file or the new one, never a mixture.

A kill can leave the temporary file behind. Its name says whose it is::

    .<target name>.pyjam-<host>-<pid>-<token>.part

and :func:`remove_stale_temporaries` deletes those of a target whose writer
(same host, that pid) no longer runs; it is called before every write, so a
stale file lives at most until the next write to the same target.
"""
from __future__ import annotations

import os
import re
import secrets
import socket

__all__ = ["temporary_path", "remove_stale_temporaries", "replace", "check_writable_target"]

_HOST = re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname()) or "host"


def _pattern(base):
    return re.compile(r"^\." + re.escape(base) + r"\.pyjam-(?P<host>.+)-(?P<pid>\d+)-[0-9a-f]{8}\.part$")


def temporary_path(path) -> str:
    """A fresh temporary name next to ``path``, recognisable as this process's."""
    path = os.path.abspath(os.fspath(path))
    d, base = os.path.split(path)
    return os.path.join(d, f".{base}.pyjam-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}.part")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # exists, owned by someone else
        return True
    return True


def remove_stale_temporaries(path) -> list:
    """Delete the temporary files of ``path`` left by dead writers on this host; return their names."""
    path = os.path.abspath(os.fspath(path))
    d, base = os.path.split(path)
    pat = _pattern(base)
    removed: list[str] = []
    try:
        names = os.listdir(d)
    except OSError:
        return removed
    for name in names:
        m = pat.match(name)
        if m and m["host"] == _HOST and int(m["pid"]) != os.getpid() and not _alive(int(m["pid"])):
            try:
                os.unlink(os.path.join(d, name))
                removed.append(name)
            except OSError:
                pass
    return removed


def replace(tmp, path, *, fsync=False) -> None:
    """Give ``tmp`` the usual file mode and rename it over ``path`` (atomic)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    if fsync:
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    os.replace(tmp, path)


def check_writable_target(path, what="output") -> str:
    """Check, before any work, that ``path`` can be created or replaced by a file.

    Raises ``ValueError`` naming ``path`` when it is a directory, its
    directory does not exist or is not writable.
    """
    path = os.fspath(path)
    if not path:
        raise ValueError(f"{what} path is empty")
    if os.path.isdir(path):
        raise ValueError(f"{what} {path!r} is a directory; give a file name (e.g. {os.path.join(path, 'run.h5')!r})")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ValueError(f"cannot write {what} {path!r}: directory {d!r} does not exist")
    if not os.access(d, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {what} {path!r}: directory {d!r} is not writable")
    if os.path.exists(path) and not os.access(path, os.R_OK):
        raise ValueError(f"cannot read existing {what} {path!r} (permission denied)")
    return path
