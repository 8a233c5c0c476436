"""Named layouts of packed vectors: one object says where each part of a vector lives.

Compiled Functions take and return flat vectors (a controller's memory and parameters, an
integrator's state). A :class:`Layout` names their parts once, with their shapes, so that the
code that packs a vector and every piece that reads it agree by construction, on numpy arrays
and on CasADi symbols alike:

>>> import numpy as np
>>> state = Layout([("t", 1), ("h", 1), ("y", 4)])
>>> z = state.pack(t=0.0, h=1e-3, y=np.arange(4.0))
>>> state.size, float(state.get(z, "h")), state.get(z, "y").tolist()
(6, 0.001, [0.0, 1.0, 2.0, 3.0])
"""

import casadi as ca
import numpy as np

from ..errors import InputError

__all__ = ["Layout"]

_CASADI = (ca.SX, ca.MX, ca.DM)


class Layout:
    """The parts of a packed vector, in order, each with a name and a shape.

    Parameters
    ----------
    fields : sequence of (str, int) or (str, (int, int))
        Name and size (a vector), or name and ``(rows, columns)`` (a matrix stored column by
        column, as CasADi's ``vec`` does).

    Attributes
    ----------
    names : tuple of str
    size : int
        Length of the packed vector.
    """

    def __init__(self, fields):
        self._shapes, self._slices = {}, {}
        start = 0
        for name, shape in fields:
            if name in self._shapes:
                raise ValueError(f"layout field {name!r} given twice")
            shape = (int(shape), 1) if np.isscalar(shape) else (int(shape[0]), int(shape[1]))
            size = shape[0] * shape[1]
            self._shapes[name] = shape
            self._slices[name] = slice(start, start + size)
            start += size
        self.names = tuple(self._shapes)
        self.size = start

    def __repr__(self):
        parts = ", ".join(f"{k}{'' if self._shapes[k][1] == 1 else self._shapes[k]}[{self._slices[k].start}:"
                          f"{self._slices[k].stop}]" for k in self.names)
        return f"Layout({parts})"

    def __contains__(self, name):
        return name in self._shapes

    def slice(self, name):
        """Where ``name`` lives in the packed vector (a ``slice``)."""
        return self._slices[name]

    def index(self, name):
        """The index of the one-entry part ``name``."""
        s = self._slices[name]
        if s.stop - s.start != 1:
            raise ValueError(f"layout field {name!r} has {s.stop - s.start} entries, not one")
        return s.start

    def shape(self, name):
        """``(rows, columns)`` of ``name``."""
        return self._shapes[name]

    def get(self, vector, name):
        """The part ``name`` of ``vector`` (numpy or CasADi): a scalar for one entry, a matrix reshaped
        column by column, a vector otherwise (a numpy view where numpy allows one)."""
        rows, cols = self._shapes[name]
        s = self._slices[name]
        if isinstance(vector, _CASADI):
            part = vector[s.start:s.stop]
            return ca.reshape(part, rows, cols) if cols > 1 else part
        part = np.asarray(vector)[..., s]
        if rows * cols == 1:
            return part[..., 0]
        return part.reshape(part.shape[:-1] + (cols, rows)).swapaxes(-1, -2) if cols > 1 else part

    def unpack(self, vector):
        """Every part of ``vector`` by name (a dict, in layout order)."""
        return {name: self.get(vector, name) for name in self.names}

    def set(self, vector, name, value):
        """Write ``value`` into the part ``name`` of the numpy ``vector`` in place; returns ``vector``."""
        vector[self._slices[name]] = np.ravel(np.asarray(value, dtype=float), order="F")
        return vector

    def pack(self, **parts):
        """The packed vector from every part by name: numpy when all parts are numbers, CasADi otherwise.

        Raises
        ------
        InputError
            A part is missing, unknown or of the wrong size.
        """
        missing = [k for k in self.names if k not in parts]
        unknown = [k for k in parts if k not in self._shapes]
        if missing or unknown:
            raise InputError(f"missing {missing}, unknown {unknown}; the layout is {list(self.names)}",
                             argument="parts")
        symbolic = any(isinstance(parts[k], (ca.SX, ca.MX)) for k in self.names)
        pieces = []
        for name in self.names:
            rows, cols = self._shapes[name]
            value = parts[name]
            if symbolic:
                piece = ca.vec(value if isinstance(value, _CASADI) else ca.DM(np.asarray(value, dtype=float)))
                if piece.numel() != rows * cols:
                    raise InputError(f"{name} has {piece.numel()} entries, the layout {rows * cols}",
                                     argument=name)
            else:
                piece = np.ravel(np.asarray(value, dtype=float), order="F")
                if piece.size != rows * cols:
                    raise InputError(f"{name} has {piece.size} entries, the layout {rows * cols}", argument=name)
            pieces.append(piece)
        return ca.vertcat(*pieces) if symbolic else np.concatenate(pieces) if pieces else np.zeros(0)
