"""The serialised FMU state: a versioned, typed container that holds data only.

A serialised state is untrusted input (a file passed between users and tools), so reading
it never executes anything: no pickle, numpy arrays are read with ``allow_pickle=False``
and only boolean/integer/float dtypes are accepted.

Layout (all integers little-endian)::

    MAGIC (8 bytes) | format version (uint32) | header length H (uint32) | header (H bytes,
    UTF-8 JSON) | array data | SHA-256 of everything before it (32 bytes)

The header is ``{"guid": ..., "tree": ..., "arrays": [[offset, length], ...]}``. ``tree`` is
the state: JSON objects, strings, numbers, booleans and null, where an array is written as
``{"__array__": i}``, i indexing ``arrays`` (an ``.npy`` blob at that offset of the array
data). JSON keeps int and float apart and Python writes floats with their shortest exact
repr, so scalars round-trip bit for bit (±inf and NaN as JSON's common extensions).
A plain dict key ``"__array__"`` is refused when writing.

:func:`layout` and :func:`first_difference` compare a decoded state with the one an
instance holds (keys, scalar kinds, array dtypes and shapes).
"""
from __future__ import annotations

import hashlib
import io
import json
import struct
from typing import Any

import numpy as np

MAGIC = b"RTFMUST\x00"
FORMAT_VERSION = 1
_PREFIX = struct.Struct("<8sII")
_DIGEST = 32
#: dtype kinds a state array may have: boolean, signed/unsigned integer, float
ARRAY_KINDS = "biuf"
_ARRAY = "__array__"


class StateFormatError(ValueError):
    """The bytes are not a valid serialised state of this format (the message says why)."""


# ---------------------------------------------------------------------- writing
def encode(tree: Any, guid: str | None) -> bytes:
    """Serialise ``tree`` (dicts with str keys, numpy arrays of kinds ARRAY_KINDS, bool, int,
    float, str, None) for the FMU with ``guid``. TypeError for anything else."""
    blobs: list[bytes] = []

    def enc(obj):
        if isinstance(obj, dict):
            out = {}
            for k, v in obj.items():
                if not isinstance(k, str) or k == _ARRAY:
                    raise TypeError(f"state key {k!r}: keys must be strings other than {_ARRAY!r}")
                out[k] = enc(v)
            return out
        if isinstance(obj, np.ndarray):
            if obj.dtype.kind not in ARRAY_KINDS:
                raise TypeError(f"state array of dtype {obj.dtype}: only kinds {ARRAY_KINDS!r} are stored")
            buf = io.BytesIO()
            np.save(buf, obj, allow_pickle=False)
            blobs.append(buf.getvalue())
            return {_ARRAY: len(blobs) - 1}
        if isinstance(obj, np.generic):
            obj = obj.item()
        if obj is None or isinstance(obj, (bool, int, float, str)):
            return obj
        raise TypeError(f"state value of type {type(obj).__name__} cannot be stored (data only)")

    tree_json = enc(tree)
    offsets, pos = [], 0
    for b in blobs:
        offsets.append([pos, len(b)])
        pos += len(b)
    return _frame({"guid": guid, "tree": tree_json, "arrays": offsets}, blobs)


def _frame(header: dict, blobs: list[bytes], version: int = FORMAT_VERSION) -> bytes:
    """MAGIC, version, header, array data and the checksum (also used by tests to build
    containers with chosen contents)."""
    head = json.dumps(header, separators=(",", ":")).encode("utf-8")
    body = _PREFIX.pack(MAGIC, version, len(head)) + head + b"".join(blobs)
    return body + hashlib.sha256(body).digest()


# ---------------------------------------------------------------------- reading
def decode(data: bytes) -> tuple[str | None, Any]:
    """(guid, tree) from serialised bytes; StateFormatError on anything malformed."""
    data = bytes(data)
    if len(data) < _PREFIX.size + _DIGEST:
        raise StateFormatError(f"{len(data)} bytes is too short to be a serialised railtrack FMU state")
    magic, version, hlen = _PREFIX.unpack_from(data)
    if magic != MAGIC:
        raise StateFormatError(
            f"not a serialised railtrack FMU state (the bytes start with {data[:8]!r}, expected {MAGIC!r})")
    if version != FORMAT_VERSION:
        raise StateFormatError(f"state format version {version} is not supported (this FMU reads version "
                               f"{FORMAT_VERSION})")
    body, digest = data[:-_DIGEST], data[-_DIGEST:]
    if hashlib.sha256(body).digest() != digest:
        raise StateFormatError("checksum mismatch: the serialised state is truncated or corrupted")
    start = _PREFIX.size
    if start + hlen > len(body):
        raise StateFormatError(f"header length {hlen} runs past the end of the state")
    try:
        header = json.loads(body[start:start + hlen].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise StateFormatError(f"the state header is not valid JSON ({exc})") from None
    if not (isinstance(header, dict) and set(header) == {"guid", "tree", "arrays"}
            and (header["guid"] is None or isinstance(header["guid"], str))
            and isinstance(header["arrays"], list)):
        raise StateFormatError("the state header does not have the fields guid, tree and arrays")
    payload = body[start + hlen:]
    arrays = [_read_array(payload, i, entry) for i, entry in enumerate(header["arrays"])]
    return header["guid"], _resolve(header["tree"], arrays)


def _read_array(payload: bytes, i: int, entry) -> np.ndarray:
    if not (isinstance(entry, list) and len(entry) == 2 and all(type(v) is int and v >= 0 for v in entry)
            and entry[0] + entry[1] <= len(payload)):
        raise StateFormatError(f"array {i}: bad location {entry!r} (the data has {len(payload)} bytes)")
    off, n = entry
    f = io.BytesIO(payload[off:off + n])
    fmt = np.lib.format
    try:  # the .npy header first: dtype and size are checked before any allocation
        version = fmt.read_magic(f)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f".npy version {version} is not accepted")
        read_header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, _, dtype = read_header(f)
        if dtype.kind not in ARRAY_KINDS or dtype.fields is not None or dtype.subdtype is not None:
            raise ValueError(f"dtype {dtype} is not a boolean, integer or float scalar type")
        size = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if size > n - f.tell():
            raise ValueError(f"shape {shape} of {dtype} needs {size} bytes, the blob has {n - f.tell()}")
        f.seek(0)
        arr = fmt.read_array(f, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any malformed .npy is a format error
        raise StateFormatError(f"array {i}: not a plain numpy array ({exc})") from None
    return arr


def _resolve(obj, arrays):
    if isinstance(obj, dict):
        if set(obj) == {_ARRAY}:
            i = obj[_ARRAY]
            if type(i) is not int or not 0 <= i < len(arrays):
                raise StateFormatError(f"array reference {i!r} is out of range (0..{len(arrays) - 1})")
            return arrays[i]
        return {k: _resolve(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        raise StateFormatError("lists are not part of the state format")
    return obj


# ---------------------------------------------------------------------- checking
def _kind(obj) -> str:
    if obj is None:
        return "null"
    if isinstance(obj, (bool, np.bool_)):
        return "bool"
    if isinstance(obj, (int, float, np.integer, np.floating)):
        return "number"
    if isinstance(obj, str):
        return "str"
    return type(obj).__name__


def layout(obj) -> Any:
    """What a state must match: dict -> {key: layout}, array -> (dtype, shape), scalar -> kind
    ("bool", "number" for int and float, "str", "null")."""
    if isinstance(obj, dict):
        return {k: layout(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return (obj.dtype.str, obj.shape)
    return _kind(obj)


def first_difference(expected, got, path: str = "") -> str | None:
    """Where the layout ``got`` differs from ``expected`` (None when they agree)."""
    where = path or "the state"
    if isinstance(expected, dict):
        if not isinstance(got, dict):
            return f"{where}: expected a group of values, got {got!r}"
        missing = [k for k in expected if k not in got]
        extra = [k for k in got if k not in expected]
        if missing or extra:
            return f"{where}: missing {missing}, unexpected {extra}"
        for k in expected:
            d = first_difference(expected[k], got[k], f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    if expected != got:
        def show(x):
            return f"array {x[0]} of shape {x[1]}" if isinstance(x, tuple) else repr(x)
        return f"{where}: expected {show(expected)}, got {show(got)}"
    return None
