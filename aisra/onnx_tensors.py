"""Read and replace named float32 initializers of an ONNX model, on its protobuf bytes (stdlib).

Only what the adaptive readout needs (:mod:`aisra.adaptive_policy`): ``ModelProto.graph``
(field 7) → ``GraphProto.initializer`` (field 5) → ``TensorProto`` (``dims`` 1, ``data_type``
2, ``name`` 8, ``raw_data`` 9, ``float_data`` 4). Every other byte of the model is kept as it
was, so the graph that onnxruntime runs is unchanged but for the replaced weights.

:func:`overridable` lists named initializers as graph inputs too (``GraphProto.input``, field
11: ``ValueInfoProto`` name 1, type 2 → ``TypeProto.tensor_type`` 1 → ``elem_type`` 1, ``shape``
2 → ``dim`` 1 → ``dim_value`` 1), which makes onnxruntime take a value for them from the feed
when one is given (the initializer otherwise): the adapted readout runs inside the graph.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping

import numpy as np
import numpy.typing as npt

from aisra.errors import ModelError

FLOAT = 1  # TensorProto.DataType.FLOAT


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if i >= len(buf):
            raise ModelError("truncated protobuf varint in the ONNX file")
        b = buf[i]
        i += 1
        result |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return result, i


def _enc_varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _fields(buf: bytes) -> Iterator[tuple[int, int, bytes, bytes | int]]:
    """``(field, wire type, the field's whole bytes, payload)``; payload bytes for wire type 2."""
    i = 0
    while i < len(buf):
        start = i
        key, i = _varint(buf, i)
        field, wt = key >> 3, key & 7
        payload: bytes | int
        if wt == 0:
            payload, i = _varint(buf, i)
        elif wt == 1:
            payload, i = int.from_bytes(buf[i : i + 8], "little"), i + 8
        elif wt == 2:
            n, i = _varint(buf, i)
            payload, i = buf[i : i + n], i + n
        elif wt == 5:
            payload, i = int.from_bytes(buf[i : i + 4], "little"), i + 4
        else:
            raise ModelError(f"unsupported protobuf wire type {wt} in the ONNX file")
        if i > len(buf):
            raise ModelError("truncated protobuf field in the ONNX file")
        yield field, wt, buf[start:i], payload


def _ld(field: int, payload: bytes) -> bytes:
    return _enc_varint(field << 3 | 2) + _enc_varint(len(payload)) + payload


def _tensor(buf: bytes) -> tuple[str, list[int], int, npt.NDArray[np.float32] | None]:
    name, dims, dtype = "", [], 0
    raw: bytes | None = None
    floats: list[float] = []
    for field, _wt, _, p in _fields(buf):
        if field == 8 and isinstance(p, bytes):
            name = p.decode("utf-8")
        elif field == 1:
            if isinstance(p, bytes):  # packed
                j = 0
                while j < len(p):
                    v, j = _varint(p, j)
                    dims.append(v)
            else:
                dims.append(p)
        elif field == 2 and isinstance(p, int):
            dtype = p
        elif field == 9 and isinstance(p, bytes):
            raw = p
        elif field == 4:
            if isinstance(p, bytes):
                floats += list(struct.unpack(f"<{len(p) // 4}f", p))
            else:
                floats.append(struct.unpack("<f", p.to_bytes(4, "little"))[0])
    if dtype != FLOAT:
        return name, dims, dtype, None
    arr = (
        np.frombuffer(raw, dtype="<f4").astype(np.float32)
        if raw is not None
        else np.asarray(floats, dtype=np.float32)
    )
    return name, dims, dtype, arr.reshape(dims)


def _graph(model: bytes) -> bytes:
    for field, _, _, p in _fields(model):
        if field == 7 and isinstance(p, bytes):
            return p
    raise ModelError("the ONNX file has no graph")


def read_initializers(model: bytes, names: set[str] | None = None) -> dict[str, np.ndarray]:
    """The float32 initializers (all, or those in ``names``) as arrays of their dims."""
    out: dict[str, np.ndarray] = {}
    for field, _, _, p in _fields(_graph(model)):
        if field == 5 and isinstance(p, bytes):
            name, _, _, arr = _tensor(p)
            if arr is not None and (names is None or name in names):
                out[name] = arr
    return out


def replace_initializers(model: bytes, values: Mapping[str, npt.ArrayLike]) -> bytes:
    """The model's bytes with the named float32 initializers' data replaced (same shapes)."""
    todo = dict(values)

    def new_tensor(buf: bytes) -> bytes | None:
        name, dims, _, arr = _tensor(buf)
        if name not in todo or arr is None:
            return None
        v = np.asarray(todo.pop(name), dtype="<f4")
        if list(v.shape) != dims:
            raise ModelError(f"initializer {name!r} is {dims}, the new value {list(v.shape)}")
        kept = b"".join(whole for f, _, whole, _ in _fields(buf) if f not in (4, 9))
        return kept + _ld(9, v.tobytes())

    graph_parts = []
    for field, _, whole, p in _fields(_graph(model)):
        t = new_tensor(p) if field == 5 and isinstance(p, bytes) else None
        graph_parts.append(whole if t is None else _ld(5, t))
    if todo:
        raise ModelError(f"the ONNX graph has no float initializer {', '.join(sorted(todo))}")
    graph = b"".join(graph_parts)
    return b"".join(_ld(7, graph) if field == 7 else whole for field, _, whole, _ in _fields(model))


def _value_info(name: str, dims: list[int]) -> bytes:
    shape = b"".join(_ld(1, _enc_varint(1 << 3) + _enc_varint(d)) for d in dims)
    tensor = _enc_varint(1 << 3) + _enc_varint(FLOAT) + _ld(2, shape)
    return _ld(1, name.encode("utf-8")) + _ld(2, _ld(1, tensor))


def overridable(model: bytes, names: set[str]) -> bytes:
    """The model's bytes with the named float32 initializers also listed as graph inputs."""
    graph = _graph(model)
    dims = {}
    for field, _, _, p in _fields(graph):
        if field == 5 and isinstance(p, bytes):
            name, d, dtype, _ = _tensor(p)
            if name in names and dtype == FLOAT:
                dims[name] = d
    if set(dims) != names:
        raise ModelError(
            f"the ONNX graph has no float initializer {', '.join(sorted(names - set(dims)))}"
        )
    extra = b"".join(_ld(11, _value_info(n, dims[n])) for n in sorted(names))
    return b"".join(
        _ld(7, graph + extra) if field == 7 else whole for field, _, whole, _ in _fields(model)
    )


__all__ = ["overridable", "read_initializers", "replace_initializers"]
