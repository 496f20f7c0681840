"""``pyjam.load``: the packings of any pyjam HDF5 file that holds packings (a packing file or a result store)."""
from __future__ import annotations

import os

from .files import GSD, KINDS, PACKINGS, SHEAR_RUN, STORE, file_kind, kind_of, open_for_reading
from .packings import check_index, packing_file_groups, read_groups
from .store_format import read_jam_packings

__all__ = ["load"]

_ELSEWHERE = {SHEAR_RUN: "pyjam.ShearRun.load", GSD: "pyjam.load_gsd"}


def load(path, *, index=None, strict=False):
    """Read packings from a pyjam HDF5 file (a packing file or a result store).

    Parameters
    ----------
    path : str or os.PathLike
    index : int, optional
        Return only this packing (0-based) instead of the list.
    strict : bool
        Raise on the first damaged packing group instead of skipping it with
        a :class:`~pyjam.io.BadGroupWarning` that names every damaged group.

    Returns
    -------
    list of Packing (or one Packing with ``index``), each with its ``info``,
    ``jam_result`` and ``compression_result`` restored. From a result store: the
    packings of its successful jam tasks, ordered by shape, alpha, N, seed.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not an HDF5 file, not a pyjam file (a shear-run or GSD file is named
        as such, with the function that reads it), a damaged file, an index
        out of range or not an integer, the requested packing damaged, or
        (``strict``) any damaged packing (the message names the file and the
        group). A packing whose data do not match their checksum is damaged.
    """
    path = os.fspath(path)
    index = check_index(index)
    kind = file_kind(path)
    if kind == PACKINGS:
        with open_for_reading(path) as f:
            kind_of(f, path)
            return read_groups(path, packing_file_groups(f, path), index, strict)
    if kind == STORE:
        return read_jam_packings(path, index, strict, stacklevel=3)
    raise ValueError(f"{path} is {KINDS[kind][2]}, not a packing file nor a result store: read it with "
                     f"{_ELSEWHERE[kind]}")
