"""Files: HDF5 packing files (h5py), the atomic-write path and the read rule (schemas in docs/file-format.md).

:func:`save` and :func:`load` are the packing files' API; the submodules own
one kind of file each (:mod:`pyjam.io.packings`) and the one way every file is
replaced (:mod:`pyjam.io.atomic`).
"""
from .packings import (FORMAT_NAME, FORMAT_VERSION, STORE_FORMAT_NAME, BadGroupWarning, EncodedPacking, dumps,
                       encode_packing, file_kind, jam_info, load, open_for_reading, read_packing, save, set_attrs,
                       write_packing)

__all__ = ["save", "load", "write_packing", "read_packing", "encode_packing", "EncodedPacking", "open_for_reading",
           "file_kind", "jam_info", "set_attrs", "dumps", "BadGroupWarning", "FORMAT_NAME", "FORMAT_VERSION",
           "STORE_FORMAT_NAME"]
