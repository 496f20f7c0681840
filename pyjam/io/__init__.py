"""Every file pyjam writes or reads (schemas in docs/file-format.md).

One module per kind of file, and the rules they share:

- :mod:`~pyjam.io.packings`: packing files (:func:`save`) and the packing group of every HDF5 file;
- :mod:`~pyjam.io.store_format`: the on-disk encoding of a result store (its writer's logic is
  :class:`pyjam.ensemble.StoreWriter`);
- :mod:`~pyjam.io.shear_runs`: shear-run files (:meth:`pyjam.ShearRun.save` / ``load``);
- :mod:`~pyjam.io.gsd`: GSD files (:func:`save_gsd`, :func:`load_gsd`);
- :mod:`~pyjam.io.loading`: :func:`load`, the packings of a packing file or a store;
- :mod:`~pyjam.io.files`: the kinds of file, the read rule (:func:`open_for_reading`) and the
  replace rule (:func:`check_replaceable`);
- :mod:`~pyjam.io.atomic`: the one write path (temporary + rename, stale temporaries removed);
- :mod:`~pyjam.io.encoding`: JSON, attributes, text, checksums.
"""
from .encoding import checksum, dumps, jsonable, set_attrs, text
from .files import (FORMAT_NAME, FORMAT_VERSION, SHEAR_RUN_FORMAT_NAME, SHEAR_RUN_FORMAT_VERSION, STORE_FORMAT_NAME,
                    STORE_FORMAT_VERSION, check_replaceable, describe, file_kind, open_for_reading)
from .gsd import load_gsd, register_record_type, save_gsd
from .loading import load
from .packings import BadGroupWarning, EncodedPacking, encode_packing, jam_info, read_packing, save, write_packing
from .shear_runs import load_shear_run, save_shear_run

__all__ = ["save", "load", "save_gsd", "load_gsd", "register_record_type", "save_shear_run", "load_shear_run",
           "write_packing", "read_packing", "encode_packing", "EncodedPacking", "open_for_reading", "file_kind",
           "describe", "check_replaceable", "jam_info", "set_attrs", "dumps", "jsonable", "text", "checksum",
           "BadGroupWarning", "FORMAT_NAME", "FORMAT_VERSION", "STORE_FORMAT_NAME", "STORE_FORMAT_VERSION",
           "SHEAR_RUN_FORMAT_NAME", "SHEAR_RUN_FORMAT_VERSION"]
