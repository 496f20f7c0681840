"""pyjam.io.encoding: JSON of NumPy values, scalar attributes, decoded text, checksums."""
import json

import h5py
import numpy as np
import pytest

from pyjam.io.encoding import attr_value, checksum, dumps, jsonable, set_attrs, text


def test_json_of_numpy_values_and_records():
    class Rec:
        def to_dict(self):
            return {"a": np.float64(1.5)}
    obj = {"i": np.int64(3), "f": np.float32(0.5), "b": np.bool_(True), "a": np.arange(3), "r": Rec(),
           "other": object}
    back = json.loads(dumps(obj))
    assert back["i"] == 3 and back["f"] == 0.5 and back["b"] is True and back["a"] == [0, 1, 2]
    assert back["r"] == {"a": 1.5} and back["other"].startswith("<class")
    assert jsonable(obj) == back
    assert json.loads(dumps({"x": 2 ** 64})) == {"x": 2 ** 64}          # JSON holds any integer


def test_attr_value_refuses_what_hdf5_cannot_hold_exactly(tmp_path):
    assert attr_value(2 ** 63 - 1) == 2 ** 63 - 1 and attr_value(-(2 ** 63)) == -(2 ** 63)
    assert attr_value(2 ** 63) is None and attr_value(2 ** 64) is None and attr_value(-(2 ** 63) - 1) is None
    assert attr_value(np.bool_(False)) is False and attr_value(None) is None and attr_value([1]) is None
    with h5py.File(tmp_path / "a.h5", "w") as f:
        set_attrs(f, {"s": "x", "i": 2 ** 63 - 1, "f": 0.25, "b": True})
        assert (text(f.attrs["s"]), int(f.attrs["i"]), float(f.attrs["f"]), bool(f.attrs["b"])) == \
            ("x", 2 ** 63 - 1, 0.25, True)
        with pytest.raises(ValueError, match="'seed'.*cannot be stored"):
            set_attrs(f.create_group("g"), {"seed": 2 ** 64})


def test_text_decodes_bytes_and_zero_d_arrays():
    assert text(b"caf\xc3\xa9") == "café" and text("x") == "x" and text(np.array(b"ab")) == "ab"


def test_checksum_is_the_same_for_what_is_written_and_what_reads_back(tmp_path):
    values = {"pos": np.random.default_rng(0).random((5, 2)), "flags": np.array([True, False]),
              "ints": np.arange(4), "f32": np.arange(3, dtype=np.float32), "s": "text é", "i": 7, "f": 0.1,
              "b": False, "long": "y" * 5000}
    c = checksum(values)
    with h5py.File(tmp_path / "c.h5", "w") as f:
        for k, v in values.items():
            if isinstance(v, np.ndarray) or k == "long":
                f.create_dataset(k, data=v)
            else:
                f.attrs[k] = v
    with h5py.File(tmp_path / "c.h5", "r") as f:
        back = {k: f[k][()] for k in f}
        back.update({k: v for k, v in f.attrs.items()})
    assert isinstance(back["long"], bytes) and isinstance(back["i"], np.integer)
    assert checksum(back) == c and c.startswith("sha256:")


def test_checksum_sees_one_changed_bit_and_type():
    a = np.linspace(0, 1, 10)
    c = checksum({"a": a, "n": 3})
    b = a.copy()
    b[3] = np.nextafter(b[3], 2)
    assert checksum({"a": b, "n": 3}) != c
    assert checksum({"a": a, "n": 3.0}) != c                 # an int is not a float
    assert checksum({"a": a.astype(np.float32), "n": 3}) != c
    assert checksum({"a": a.reshape(2, 5), "n": 3}) != c
    assert checksum({"b": a, "n": 3}) != c                   # names count
    assert checksum({"n": 3, "a": a}) == c                   # order does not
    with pytest.raises(ValueError, match="cannot checksum"):
        checksum({"x": None})
