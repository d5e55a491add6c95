"""Messages encoded in bulk with numpy: many messages of one fixed layout at a time.

A run logs ~270 messages per simulated second; encoding each through Python (a ``%`` template per
plot row, a protobuf message filled field by field per /tf message) cost ~10 us a message. Here the
messages of a chunk of records are encoded at once.

- :class:`JsonRows`: plot rows (``tankmj.Timeseries`` JSON) of several topics at once, written by a
  compiled loop: ``{"timestamp":{"sec":..,"nsec":..},"key":number,...}``, the text the ``%.10g``
  templates of :meth:`tankmj.log.RunLog.row_writer` write, byte for byte.
- :class:`FramesEncoder`: ``foxglove.FrameTransforms`` for fixed (parent, child) pairs, in
  protobuf's wire format (field numbers of Foxglove's schema; every double written, zeros too, which a
  decoder reads as the same message).
- :func:`points_bytes`, :func:`fixed32_bytes`: a repeated ``foxglove.Point3`` / packed ``fixed32``
  field, to merge into a protobuf message (``MergeFromString``) instead of adding points one by one.
"""

from __future__ import annotations

import json

import numpy as np

__all__ = ["JsonRows", "FramesEncoder", "points_bytes", "fixed32_bytes", "varint"]


_SMALL = [bytes([i]) for i in range(128)]


def varint(n: int) -> bytes:
    """The protobuf varint of ``n`` >= 0."""
    if n < 128:
        return _SMALL[n]
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _tag(field: int, wire: int) -> bytes:
    return varint(field << 3 | wire)


# one Point3 in a repeated field: tag, length 27, then x, y, z (tag, double each)
_POINT = np.dtype([("tag", "u1"), ("len", "u1"), ("tx", "u1"), ("x", "<f8"), ("ty", "u1"), ("y", "<f8"),
                   ("tz", "u1"), ("z", "<f8")])


def points_bytes(field: int, P) -> bytes:
    """A repeated ``foxglove.Point3`` field ``field`` (< 16: a one-byte tag) holding the points ``P`` (n, 3)."""
    if not 0 < field < 16:
        raise ValueError(f"field {field}: a one-byte tag is 1..15")
    P = np.asarray(P, dtype="<f8").reshape(-1, 3)
    a = np.empty(len(P), dtype=_POINT)
    a["tag"], a["len"], a["tx"], a["ty"], a["tz"] = field << 3 | 2, 27, 0x09, 0x11, 0x19
    a["x"], a["y"], a["z"] = P[:, 0], P[:, 1], P[:, 2]
    return a.tobytes()


def fixed32_bytes(field: int, idx) -> bytes:
    """A packed repeated ``fixed32`` field ``field`` holding ``idx``."""
    data = np.asarray(idx, dtype="<u4").tobytes()
    return _tag(field, 2) + varint(len(data)) + data if data else b""


# --------------------------------------------------------------------------
# plot rows as JSON text (tankmj.log._compiled: a compiled loop)
# --------------------------------------------------------------------------
_RANGE = (1e-280, 1e280)  # a value outside it (but 0) sends its row through the exact path


class JsonRows:
    """Plot rows of several topics at once, topic ``i`` with the fields ``keys[i]``:
    ``encode(t_ns, values)`` -> per topic, one JSON text per row (``{"timestamp":{"sec":..,"nsec":..},
    "key":number,...}``, numbers as ``%.10g`` writes them); ``values[i]`` (R, len(keys[i])),
    ``t_ns`` (R,) log times. None for a row that needs the exact path: a non-finite value, one beyond
    1e+-280, or one whose 10th digit is within 1e-5 of a rounding tie (~1 in 10^5 numbers: the loop
    scales by a rounded power of ten, ``%`` rounds exactly)."""

    def __init__(self, keys):
        from . import _compiled  # compiled (numba): imported only by a writer

        self._kernel = _compiled
        self.keys = [tuple(k) for k in keys]
        texts = [("," + json.dumps(k) + ":").encode() for ks in self.keys for k in ks]
        self._keys = np.frombuffer(b"".join(texts), dtype=np.uint8)
        self._key_at = np.cumsum([0] + [len(t) for t in texts]).astype(np.int64)
        self._topic_end = np.cumsum([len(k) for k in self.keys]).astype(np.int64)
        # bytes per row: heads, keys, numbers (at most 17 characters each), closing braces
        self._row_max = len(self.keys) * 64 + len(self._keys) + 24 * len(texts)

    def encode(self, t_ns, values) -> list:
        V = np.ascontiguousarray(np.column_stack(values), dtype=np.float64)
        R, C = len(V), len(self.keys)
        sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
        out = np.empty(R * self._row_max, dtype=np.uint8)
        ends = np.empty((R, C), dtype=np.int64)
        ok = np.empty((R, C), dtype=np.bool_)
        k = self._kernel
        k.json_rows(sec, nsec, V, self._keys, self._key_at, self._topic_end, _RANGE[0], _RANGE[1], out, ends, ok,
                    k.POW10, k.H0, k.H1)
        if R == 0:
            return [[] for _ in range(C)]
        flat = out[:ends[-1, -1]].tobytes()
        e = ends.ravel()
        starts = np.empty_like(e)
        starts[0] = 0
        starts[1:] = e[:-1]
        starts, e = starts.reshape(R, C).T.tolist(), ends.T.tolist()
        res = [[flat[a:b] for a, b in zip(starts[i], e[i])] for i in range(C)]
        if not ok.all():
            for j, i in zip(*np.nonzero(~ok)):
                res[i][j] = None
        return res


# --------------------------------------------------------------------------
# foxglove.FrameTransforms in wire format
# --------------------------------------------------------------------------
class FramesEncoder:
    """``foxglove.FrameTransforms`` for fixed (parent, child) pairs: ``encode(t_ns, values)`` ->
    one message (bytes) per row of ``values`` (R, 7 per pair: translation x, y, z; quaternion w, x, y, z,
    MuJoCo's order), every transform stamped ``t_ns[j]`` (log time, ns); written by a compiled loop
    (:func:`tankmj.log._compiled.frames_wire`)."""

    def __init__(self, pairs):
        from . import _compiled  # compiled (numba): imported only by a writer

        self._kernel = _compiled.frames_wire
        self.pairs = [(p.encode(), c.encode()) for p, c in pairs]
        self.n = len(self.pairs)
        fields = [b"\x12" + varint(len(p)) + p + b"\x1a" + varint(len(c)) + c for p, c in self.pairs]
        self._names = np.frombuffer(b"".join(fields), dtype=np.uint8)
        self._name_at = np.cumsum([0] + [len(f) for f in fields]).astype(np.int64)
        self._row_max = sum(len(f) + 2 + 2 + 12 + 29 + 38 + 2 for f in fields)

    def encode(self, t_ns, values) -> list:
        v = np.ascontiguousarray(values, dtype="<f8")
        R = len(v)
        if R == 0:
            return []
        sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
        out = np.empty(R * self._row_max, dtype=np.uint8)
        ends = np.empty(R, dtype=np.int64)
        self._kernel(sec, nsec, v.view(np.uint8).reshape(R, -1), self._names, self._name_at, out, ends)
        flat = out[:ends[-1]].tobytes()
        e = [0, *ends.tolist()]
        return [flat[e[j]:e[j + 1]] for j in range(R)]
