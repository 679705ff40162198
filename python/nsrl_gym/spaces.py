"""Space descriptions and observation/action codecs for the bridge.

Observations are flattened on the worker side and sent as raw bytes: ``uint8``
observations (images) as one byte per element, everything else as
little-endian ``float32``.  ``Dict`` and ``Tuple`` observations are flattened
exactly as ``gymnasium.spaces.flatten`` does (``Discrete`` parts one-hot);
top-level ``Discrete``/``MultiDiscrete``/``MultiBinary`` observations keep
their integer values.
"""

import struct

import numpy as np
from gymnasium import spaces

SUPPORTED = "Discrete, Box, MultiDiscrete, MultiBinary, and Dict/Tuple of these (observations only)"


class UnsupportedSpace(Exception):
    """A space the bridge cannot carry."""


def _bounds(a):
    """Bounds as JSON-safe values: finite floats, or the strings 'inf'/'-inf'."""
    flat = np.asarray(a, dtype=np.float64).ravel()
    if flat.size > 0 and np.all(flat == flat[0]):
        v = float(flat[0])
        return {"uniform": _num(v)}
    return {"values": [_num(float(v)) for v in flat]}


def _num(v):
    if v == float("inf"):
        return "inf"
    if v == float("-inf"):
        return "-inf"
    return v


def _check_leaf(space, where):
    if isinstance(space, (spaces.Box, spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary)):
        return
    if isinstance(space, (spaces.Dict, spaces.Tuple)):
        for k, s in (space.spaces.items() if isinstance(space, spaces.Dict) else enumerate(space.spaces)):
            _check_leaf(s, f"{where}[{k!r}]")
        return
    raise UnsupportedSpace(f"unsupported {where} space {space}; supported: {SUPPORTED}")


class ObsCodec:
    """Turns one observation of ``space`` into bytes, and describes the result."""

    def __init__(self, space):
        _check_leaf(space, "observation")
        self.space = space
        if isinstance(space, spaces.Discrete):
            self.dtype = "f32"
            self.desc = {"kind": "discrete", "n": int(space.n), "start": int(space.start)}
            self.size = 1
            self.encode = lambda o: np.float32(o).tobytes()
        elif isinstance(space, spaces.MultiDiscrete) and space.nvec.ndim == 1 and not np.any(space.start):
            self.dtype = "f32"
            self.desc = {"kind": "multi_discrete", "nvec": [int(n) for n in space.nvec]}
            self.size = len(space.nvec)
            self.encode = lambda o: np.asarray(o, dtype=np.float32).tobytes()
        elif isinstance(space, spaces.MultiBinary) and np.ndim(space.n) == 0:
            self.dtype = "f32"
            self.desc = {"kind": "multi_discrete", "nvec": [2] * int(space.n)}
            self.size = int(space.n)
            self.encode = lambda o: np.asarray(o, dtype=np.float32).tobytes()
        elif isinstance(space, spaces.Box):
            self._box(space.low, space.high, space.shape, space.dtype)
            if self.dtype == "u8":
                self.encode = lambda o: np.ascontiguousarray(o, dtype=np.uint8).tobytes()
            else:
                self.encode = lambda o: np.asarray(o, dtype=np.float32).tobytes()
        else:
            # Dict, Tuple, MultiBinary/MultiDiscrete of higher rank or with a
            # start: flattened exactly as gymnasium.spaces.flatten does.
            flat = spaces.flatten_space(space)
            self._box(flat.low, flat.high, flat.shape, flat.dtype)
            if self.dtype == "u8":
                self.encode = lambda o: spaces.flatten(space, o).astype(np.uint8).tobytes()
            else:
                self.encode = lambda o: spaces.flatten(space, o).astype(np.float32).tobytes()
        self.nbytes = self.size * (1 if self.dtype == "u8" else 4)

    def _box(self, low, high, shape, dtype):
        self.dtype = "u8" if np.dtype(dtype) == np.uint8 else "f32"
        self.size = int(np.prod(shape)) if len(shape) else 1
        self.desc = {
            "kind": "box",
            "shape": [int(d) for d in shape],
            "low": _bounds(low),
            "high": _bounds(high),
        }


class ActCodec:
    """Turns actions sent by nsrl (raw little-endian bytes) into Gymnasium actions."""

    def __init__(self, space):
        self.space = space
        if isinstance(space, spaces.Discrete):
            self.desc = {"kind": "discrete", "n": int(space.n), "start": int(space.start)}
            self.width, self.dtype = 1, np.int64
            self.decode = lambda a: int(a[0])
        elif isinstance(space, spaces.Box):
            self.desc = {
                "kind": "box",
                "shape": [int(d) for d in space.shape],
                "low": _bounds(space.low),
                "high": _bounds(space.high),
            }
            self.width = int(np.prod(space.shape)) if space.shape else 1
            self.dtype = np.float32
            shape, dt = space.shape, space.dtype
            self.decode = lambda a: a.reshape(shape).astype(dt)
        elif isinstance(space, spaces.MultiDiscrete) and space.nvec.ndim == 1:
            # nsrl's MultiDiscrete elements start at 0; Gymnasium's `start` is added here.
            self.desc = {"kind": "multi_discrete", "nvec": [int(n) for n in space.nvec]}
            self.width, self.dtype = len(space.nvec), np.int64
            start, dt = np.asarray(space.start, dtype=np.int64), space.dtype
            self.decode = lambda a: (a + start).astype(dt)
        elif isinstance(space, spaces.MultiBinary) and np.ndim(space.n) == 0:
            self.desc = {"kind": "multi_discrete", "nvec": [2] * int(space.n)}
            self.width, self.dtype = int(space.n), np.int64
            self.decode = lambda a: a.astype(np.int8)
        else:
            raise UnsupportedSpace(
                f"unsupported action space {space}; supported: Discrete, Box, "
                "one-dimensional MultiDiscrete, MultiBinary"
            )
        self.nbytes = self.width * 8 if self.dtype == np.int64 else self.width * 4
        self._np_dtype = np.dtype(self.dtype).newbyteorder("<")

    def unpack(self, body, offset, k):
        """The ``k`` actions stored in ``body`` from ``offset``, decoded."""
        if isinstance(self.space, spaces.Discrete):
            # Plain ints, no NumPy round trip: the common case, kept fast.
            return struct.unpack_from(f"<{k}q", body, offset)
        a = np.frombuffer(body, dtype=self._np_dtype, count=k * self.width, offset=offset)
        return [self.decode(row) for row in a.reshape(k, self.width)]
