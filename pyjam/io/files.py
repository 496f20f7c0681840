"""The kinds of file pyjam writes, the one rule for reading them and the one rule for replacing them.

Kinds (schemas in docs/file-format.md):

- ``packings``: HDF5, ``format = "pyjam"``, written by :func:`pyjam.save`;
- ``store``: HDF5, ``format = "pyjam-store"``, written by :mod:`pyjam.ensemble` (``pyjam jam -o``);
- ``shear-run``: HDF5, ``format = "pyjam-shear-run"``, written by :meth:`pyjam.ShearRun.save`;
- ``gsd``: GSD (HOOMD-blue), not HDF5, written by :func:`pyjam.save_gsd` (``pyjam export``).

Reading (:func:`open_for_reading`): HDF5 files are opened read-only with
HDF5's file locking off (a reader never blocks or kills a writer, and a file
another program holds open is read, not called corrupt), and every failure
is a ``ValueError`` saying what the file is (not HDF5, truncated, damaged),
or ``FileNotFoundError``. A damaged structure inside an open file (h5py's
``RuntimeError``, ``KeyError``, ``OSError``) becomes a ``ValueError`` too
(:func:`damaged_as_value_error`).

Replacing (:func:`check_replaceable`): no writer replaces a file it cannot
identify as its own kind. A new name, an empty file or a file of the
writer's kind may be written; anything else (a result store, an HDF5 file of
another program, a text file, a file pyjam cannot read) is refused with a
``ValueError`` naming the path and what it is, unless the caller passes
``overwrite=True``. Only regular files are written, through symlinks to the
real file (:func:`pyjam.io.atomic.check_writable_target`).
"""
from __future__ import annotations

import contextlib
import errno
import os
import stat

from . import atomic
from .encoding import text

__all__ = ["PACKINGS", "STORE", "SHEAR_RUN", "GSD", "KINDS", "FORMAT_NAME", "FORMAT_VERSION", "STORE_FORMAT_NAME",
           "STORE_FORMAT_VERSION", "SHEAR_RUN_FORMAT_NAME", "SHEAR_RUN_FORMAT_VERSION", "GSD_MAGIC",
           "open_for_reading", "format_of", "check_version", "kind_of", "file_kind", "describe",
           "check_replaceable", "damaged_as_value_error", "error_text", "HDF5_ERRORS"]

#: The kinds of file pyjam writes, as :func:`kind_of` names them.
PACKINGS, STORE, SHEAR_RUN, GSD = "packings", "store", "shear-run", "gsd"

#: ``format`` attribute of a packing file (:func:`pyjam.save`).
FORMAT_NAME = "pyjam"
#: 2: the Perram-Wertheim knobs are stored as ``pw_tol`` / ``pw_maxit`` (1: ``newton_tol`` / ``newton_maxit``;
#: both are read). The same for the three HDF5 kinds.
FORMAT_VERSION = 2
#: ``format`` attribute of a result store (:mod:`pyjam.ensemble`).
STORE_FORMAT_NAME = "pyjam-store"
#: Newest ``format_version`` of a result store (see :data:`pyjam.io.files.FORMAT_VERSION`).
STORE_FORMAT_VERSION = 2
#: ``format`` attribute of a shear-run file (:meth:`pyjam.ShearRun.save`).
SHEAR_RUN_FORMAT_NAME = "pyjam-shear-run"
#: Newest ``format_version`` of a shear-run file (see :data:`pyjam.io.files.FORMAT_VERSION`).
#: 3: every field of :class:`pyjam.ShearRecord` per step (``energy_per_particle``, ``f_r_monomer`` for every
#: shape, ``stop`` and ``message`` as UTF-8 byte strings); versions 1 and 2 are read
#: (:meth:`pyjam.ShearRun.from_dict` completes them).
SHEAR_RUN_FORMAT_VERSION = 3
#: The first 8 bytes of every GSD file (gsd's ``GSD_MAGIC_ID``, little-endian).
GSD_MAGIC = bytes.fromhex("df65df65df65df65")

#: kind -> (format attribute, newest format_version read, what it is called)
KINDS = {PACKINGS: (FORMAT_NAME, FORMAT_VERSION, "a pyjam packing file"),
         STORE: (STORE_FORMAT_NAME, STORE_FORMAT_VERSION, "a pyjam result store"),
         SHEAR_RUN: (SHEAR_RUN_FORMAT_NAME, SHEAR_RUN_FORMAT_VERSION, "a pyjam shear-run file"),
         GSD: (None, None, "a GSD file")}
_BY_FORMAT = {fmt: kind for kind, (fmt, _, _) in KINDS.items() if fmt is not None}

#: What h5py raises when the structure inside an open file is damaged (a bad B-tree or heap, a truncated object).
HDF5_ERRORS = (OSError, RuntimeError, KeyError)


def _h5py():
    import h5py
    return h5py


def error_text(e) -> str:
    """The message of an exception (a KeyError's without the quotes of its repr; else its type)."""
    if isinstance(e, KeyError) and e.args:
        return str(e.args[0])
    return str(e) or type(e).__name__


@contextlib.contextmanager
def damaged_as_value_error(path, where=""):
    """Turn h5py's errors about a damaged file structure inside the block into a ValueError naming ``path``."""
    try:
        yield
    except HDF5_ERRORS as e:
        raise ValueError(f"{path}{where} is damaged (HDF5: {error_text(e)})") from None


def _missing(path):
    return FileNotFoundError(errno.ENOENT, "no such file", path)


def _is_gsd(path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(GSD_MAGIC)) == GSD_MAGIC
    except OSError:
        return False


def open_for_reading(path):
    """``h5py.File(path, "r")`` with HDF5 file locking off: the one way pyjam opens an HDF5 file to read.

    Raises FileNotFoundError (naming the path) or ValueError (not HDF5, truncated, damaged).
    """
    h5py = _h5py()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise _missing(path)
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{path} is {atomic.node_kind(st.st_mode)}, not a pyjam file")
    # a file can vanish between these checks (a store's journal entry merged away while a reader lists it):
    # that is FileNotFoundError, as if it had never been there, not a damaged file
    try:
        hdf5 = h5py.is_hdf5(path)
    except OSError as e:
        if not os.path.exists(path):
            raise _missing(path) from None
        raise ValueError(f"{path} cannot be read: {e}") from None
    if not hdf5:
        if not os.path.exists(path):
            raise _missing(path)
        what = describe(path)
        raise ValueError(f"{path} is not an HDF5 file ({what}; or corrupt, truncated at its start)")
    try:
        return h5py.File(path, "r", locking=False)
    except OSError as e:
        if getattr(e, "errno", None) == errno.ENOENT or not os.path.exists(path):
            raise _missing(path) from None
        msg = str(e)
        if "truncated file" in msg:
            raise ValueError(f"{path} is truncated: it is shorter than its HDF5 header says (an interrupted copy "
                             f"or download? pyjam itself replaces files only by rename; HDF5: {msg})") from None
        if "unable to lock file" in msg:
            raise ValueError(f"{path} is locked by another process (HDF5 file lock): {msg}") from None
        raise ValueError(f"{path} cannot be read as HDF5 (corrupt or damaged): {msg}") from None
    except (RuntimeError, KeyError, ValueError) as e:
        raise ValueError(f"{path} cannot be read as HDF5 (corrupt or damaged): {e}") from None


def format_of(f, path):
    """``(kind or None, format attribute, format_version)`` of the open HDF5 file ``f`` (ValueError: damaged)."""
    with damaged_as_value_error(path):
        fmt = f.attrs.get("format")
        fmt = None if fmt is None else text(fmt)
        kind = _BY_FORMAT.get(fmt)
        if kind == PACKINGS and "packings" not in f:
            kind = None
        ver = int(f.attrs.get("format_version", -1)) if kind is not None else None
    return kind, fmt, ver


def check_version(kind, ver, path):
    """ValueError if ``format_version`` ``ver`` of a file of ``kind`` is not one this pyjam reads."""
    newest = KINDS[kind][1]
    if ver > newest or ver < 1:
        raise ValueError(f"{path}: unsupported {KINDS[kind][2][2:]} format_version {ver} (this pyjam reads 1 to "
                         f"{newest}; a newer pyjam wrote it?)")


def kind_of(f, path) -> str:
    """The kind of the open HDF5 file ``f`` (``"packings"``, ``"store"``, ``"shear-run"``).

    ValueError for an HDF5 file of another program, a pyjam file of a newer
    ``format_version`` than this pyjam reads, or a damaged header.
    """
    kind, fmt, ver = format_of(f, path)
    if kind is None:
        raise ValueError(f"{path} is an HDF5 file but not a pyjam file (its format attribute is {fmt!r}; pyjam "
                         f"writes {', '.join(repr(k) for k in _BY_FORMAT)})")
    check_version(kind, ver, path)
    return kind


def file_kind(path) -> str:
    """``"packings"``, ``"store"``, ``"shear-run"`` or ``"gsd"``: what pyjam file ``path`` is.

    Raises FileNotFoundError, or ValueError for any other file (not a pyjam
    file, a newer format_version, unreadable).
    """
    path = os.fspath(path)
    if os.path.isfile(path) and _is_gsd(path):
        return GSD
    with open_for_reading(path) as f:
        return kind_of(f, path)


def _identify(path):
    """``(kind or None, description)`` of an existing file; never raises."""
    try:
        st = os.stat(path)
    except OSError as e:
        return None, f"unreadable ({e.strerror or e})"
    if not stat.S_ISREG(st.st_mode):
        return None, atomic.node_kind(st.st_mode)
    if st.st_size == 0:
        return None, "an empty file"
    if _is_gsd(path):
        return GSD, KINDS[GSD][2]
    h5py = _h5py()
    try:
        hdf5 = h5py.is_hdf5(path)
    except OSError:
        hdf5 = False
    if hdf5:
        try:
            with open_for_reading(path) as f:
                kind, fmt, ver = format_of(f, path)
        except ValueError as e:
            return None, f"a damaged HDF5 file ({str(e).replace(f'{path} ', '')})"
        if kind is None:
            return None, f"an HDF5 file of another program (format attribute {fmt!r})"
        try:
            check_version(kind, ver, path)
        except ValueError:
            return None, f"{KINDS[kind][2]} of format_version {ver}, newer than this pyjam reads"
        return kind, KINDS[kind][2]
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError as e:
        return None, f"unreadable ({e.strerror or e})"
    try:
        head.decode("utf-8")
        is_text = b"\0" not in head
    except UnicodeDecodeError as e:
        is_text = e.start > len(head) - 4 and b"\0" not in head      # cut inside a multi-byte character
    return None, "a text file" if is_text else "a file of another kind (not HDF5, not GSD, not text)"


def describe(path) -> str:
    """What the existing file ``path`` is, in words ("a pyjam result store", "a text file", ...); never raises."""
    return _identify(os.fspath(path))[1]


def check_replaceable(path, kind, *, overwrite=False, what="file", hint=None) -> str:
    """The real path a writer of ``kind`` may write for ``path`` (the replace rule); ValueError otherwise.

    Allowed: a new name, an empty file, an existing file of the writer's own
    ``kind``, or (``overwrite=True``) any regular file. Refused (ValueError
    naming the path and what it is): anything else, and every non-regular
    target. Symlinks are resolved (the link's target is written).

    Parameters
    ----------
    path : str or os.PathLike
    kind : {"packings", "shear-run", "gsd"}
        What the writer writes.
    overwrite : bool
        Replace a regular file of any kind (a result store too: its results are lost).
    what : str
        What the path is called in messages ("file", "output", ...).
    hint : str, optional
        How the caller can force it (default: "pass overwrite=True").
    """
    real = atomic.check_writable_target(path, what)
    if not os.path.exists(real) or overwrite:
        return real
    found, description = _identify(real)
    if found == kind or description == "an empty file":
        return real
    path = os.fspath(path)
    extra = "; a store is otherwise replaced only by its own writer, with fresh=True / --fresh" if found == STORE \
        else ""
    raise ValueError(f"{path} exists and is {description}; refusing to replace it with {KINDS[kind][2]} "
                     f"(choose another path, or {hint or 'pass overwrite=True'} to replace it{extra})")
