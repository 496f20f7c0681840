"""The one way pyjam writes a file: a recognisable temporary next to it, then an atomic rename.

Every file pyjam writes (a packing file, a result store and its journal
entries, a shear-run file, a GSD file) is written by :func:`replacing`: under
a temporary name in the same directory, then renamed over the target with
:func:`os.replace` (atomic on POSIX file systems), so a process killed at any
moment leaves either the old file or the new one, never a mixture, and a
reader that has the old file open keeps a consistent view.

The target is first checked by :func:`check_writable_target`: symlinks are
resolved (the real file is written and the link stays a link), and only a
regular file (or a new name) is written: a directory, a device such as
``/dev/null``, a FIFO or a socket is refused, since a rename would replace
the node by a regular file. Whether an existing file may be replaced at all
(is it of the writer's own kind?) is :func:`pyjam.io.files.check_replaceable`.

A kill can leave the temporary file behind. Its name says whose it is::

    .<target name>.pyjam-<host>-<pid>-<token>.part

and :func:`remove_stale_temporaries` deletes those of a target whose writer
(same host, that pid) no longer runs; :func:`replacing` calls it before every
write, so a stale file lives at most until the next write to the same target
(:func:`remove_stale_temporaries_in` cleans a whole directory, e.g. a store's
journal when its writer opens it).
"""
from __future__ import annotations

import contextlib
import os
import re
import secrets
import socket
import stat

__all__ = ["temporary_path", "remove_stale_temporaries", "remove_stale_temporaries_in", "replace", "replacing",
           "check_writable_target", "is_temporary", "node_kind"]

_HOST = re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname()) or "host"
_TEMPORARY = re.compile(r"^\.(?P<base>.+)\.pyjam-(?P<host>.+)-(?P<pid>\d+)-[0-9a-f]{8}\.part$")


def temporary_path(path) -> str:
    """A fresh temporary name next to ``path``, recognisable as this process's."""
    path = os.path.abspath(os.fspath(path))
    d, base = os.path.split(path)
    return os.path.join(d, f".{base}.pyjam-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}.part")


def is_temporary(name: str) -> bool:
    """Whether the file name ``name`` is one of :func:`temporary_path`'s."""
    return _TEMPORARY.match(name) is not None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # exists, owned by someone else
        return True
    return True


def _remove_stale(d, base=None) -> list:
    removed: list[str] = []
    try:
        names = os.listdir(d)
    except OSError:
        return removed
    for name in names:
        m = _TEMPORARY.match(name)
        if m is None or (base is not None and m["base"] != base):
            continue
        if m["host"] == _HOST and int(m["pid"]) != os.getpid() and not _alive(int(m["pid"])):
            try:
                os.unlink(os.path.join(d, name))
                removed.append(name)
            except OSError:
                pass
    return removed


def remove_stale_temporaries(path) -> list:
    """Delete the temporary files of ``path`` left by dead writers on this host; return their names."""
    d, base = os.path.split(os.path.abspath(os.fspath(path)))
    return _remove_stale(d, base)


def remove_stale_temporaries_in(directory) -> list:
    """Delete every temporary file in ``directory`` left by a dead writer on this host; return their names."""
    return _remove_stale(os.fspath(directory))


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


@contextlib.contextmanager
def replacing(path, *, fsync=False):
    """Write a new version of the file ``path``: the one atomic write path.

    Yields a temporary name next to ``path`` (stale temporaries of ``path``
    are removed first); when the block ends normally the temporary is renamed
    over ``path`` (after an fsync with ``fsync=True``), when it raises the
    temporary is deleted and ``path`` is untouched. ``path`` should come from
    :func:`check_writable_target` (or :func:`pyjam.io.files.check_replaceable`).
    """
    path = os.fspath(path)
    remove_stale_temporaries(path)
    tmp = temporary_path(path)
    try:
        yield tmp
        replace(tmp, path, fsync=fsync)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


_NODE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
               (stat.S_ISSOCK, "a socket"))


def node_kind(mode) -> str:
    """What a non-regular file is, from its ``st_mode`` ("a directory", "a character device", ...)."""
    for test, what in _NODE_KINDS:
        if test(mode):
            return what
    return "not a regular file"


def check_writable_target(path, what="output") -> str:
    """Check, before any work, that ``path`` can be created or replaced by a regular file.

    Symlinks are resolved: the returned path is the real file to write (and
    to lock), so writing through a link updates its target and keeps the link.

    Raises ``ValueError`` naming ``path`` when it is empty, an existing
    directory, device, FIFO or socket, when its directory does not exist or
    is not writable, or when an existing file cannot be read.
    """
    path = os.fspath(path)
    if not path:
        raise ValueError(f"{what} path is empty")
    real = os.path.realpath(path)
    shown = repr(path) if real == os.path.abspath(path) else f"{path!r} (-> {real!r})"
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise ValueError(f"cannot write {what} {shown}: {e.strerror or e}") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {shown} is a directory; give a file name (e.g. {os.path.join(path, 'run.h5')!r})")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {shown} is {node_kind(st.st_mode)}, not a regular file: pyjam writes only "
                         "regular files (a rename would replace the node by a file)")
    d = os.path.dirname(real)
    if not os.path.isdir(d):
        raise ValueError(f"cannot write {what} {shown}: directory {d!r} does not exist")
    if not os.access(d, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {what} {shown}: directory {d!r} is not writable")
    if st is not None and not os.access(real, os.R_OK):
        raise ValueError(f"cannot read existing {what} {shown} (permission denied)")
    return real
