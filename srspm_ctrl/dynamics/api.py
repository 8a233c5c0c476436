"""The numpy-facing model calls at compiled speed: one checked Function per call, compiled once per model.

Each public :class:`~srspm_ctrl.dynamics.model.Model` method evaluates one SX Function that also
computes a validity flag inside the same compiled code: the inputs are finite, the pose is within
the model's reach and joint limits, the outputs are finite (the margins share the IK's
subexpressions, so the check costs a few dozen operations). A single point is one buffered call
(no ``DM`` conversion); a batch of N points is one call of the Function mapped over N (serial in
C, or split over the machine's cores), never a Python loop over rows. Only when the flag says
something is wrong does Python look closer, to name the argument, the row, the leg or the limit.

Compilation goes through :func:`~srspm_ctrl.build.codegen.compile_functions` (one library per call
and model content, cached on disk); without a compiler the same Functions run on CasADi's virtual
machine with one warning.
"""

import os
from collections import OrderedDict

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import BufferedFunction, named_function

__all__ = ["CheckedCall", "finite_flag", "THREAD_MIN_ROWS"]

_FLOAT = np.dtype(np.float64)  # the dtype object of float64 arrays (a singleton: compared by identity)
_ND = np.ndarray
THREAD_MIN_ROWS = 2000  # batches at least this long are split over the cores (measured: below, threads cost more)
_MAPS = 8  # mapped Functions kept per call (one per batch length)


def finite_flag(*values):
    """SX scalar: 1 when every entry of ``values`` is finite (``|v| < inf`` is false for inf and NaN)."""
    total = sum(v.numel() for v in values)
    return ca.sum1(ca.vertcat(*[ca.vec(ca.fabs(v) < np.inf) for v in values])) == total


def _fast_path(shapes, inputs, trigger, ok, result):
    """A fast single-point caller for vector arguments of ``shapes`` (scalars where the shape is (1,)).

    Written out per arity: a generic loop over the arguments costs about as much as the compiled
    forward dynamics itself (measured: checks 0.3 us and copies 0.45 us for three vectors, written
    out; twice that in a loop). The copies assign to ``[...]``, not ``[:]``: no slice object is
    built per argument (0.16 us instead of 0.27 us a copy, measured).
    """
    vectors = [s for s in shapes if s != (1,)]
    ok = memoryview(ok)  # indexing a memoryview gives a Python float: cheaper than a numpy scalar (measured 40 ns)
    if len(vectors) == 1 and len(shapes) == 1:
        (s0,), (b0,) = shapes, inputs

        def call(a):
            if a.__class__ is not _ND or a.dtype is not _FLOAT or a.shape != s0:
                return None
            b0[...] = a
            trigger()
            return result.copy() if ok[0] == 1.0 else None
    elif len(shapes) == 2 and len(vectors) == 2:
        s0, s1 = shapes
        b0, b1 = inputs

        def call(a, b):
            if (a.__class__ is not _ND or a.dtype is not _FLOAT or a.shape != s0 or b.__class__ is not _ND
                    or b.dtype is not _FLOAT or b.shape != s1):
                return None
            b0[...] = a
            b1[...] = b
            trigger()
            return result.copy() if ok[0] == 1.0 else None
    elif len(shapes) == 3 and len(vectors) == 3:
        s0, s1, s2 = shapes
        b0, b1, b2 = inputs

        def call(a, b, c):
            if (a.__class__ is not _ND or a.dtype is not _FLOAT or a.shape != s0 or b.__class__ is not _ND
                    or b.dtype is not _FLOAT or b.shape != s1 or c.__class__ is not _ND or c.dtype is not _FLOAT
                    or c.shape != s2):
                return None
            b0[...] = a
            b1[...] = b
            b2[...] = c
            trigger()
            return result.copy() if ok[0] == 1.0 else None
    else:  # any other layout: the same checks in a loop
        def call(*args):
            for arg, shape, buf in zip(args, shapes, inputs):
                if arg.__class__ is _ND and arg.dtype is _FLOAT and arg.shape == shape:
                    buf[...] = arg
                elif arg.__class__ is float and shape == (1,):
                    buf[0] = arg
                else:
                    return None
            trigger()
            return result.copy() if ok[0] == 1.0 else None
    return call


class CheckedCall:
    """A Function ``(inputs...) -> (outputs..., ok)`` compiled, with buffered single and mapped batch calls.

    Parameters
    ----------
    name : str
        Function name (``forward_dynamics``, ...).
    inputs : list of SX
        Pure symbols.
    input_names, output_names : list of str
    outputs : list of SX
        Results, before the flag.
    ok : SX scalar
        1 when the call is valid.
    library : str
        Stem of the compiled library.
    spec_digest : str
        The model's digest (part of the cache key).
    options : CodegenOptions, optional

    Attributes
    ----------
    function : casadi.Function
        The SX Function (CSE'd), for operation counts and symbolic use.
    compiled : casadi.Function
        The compiled Function (or ``function`` itself without a compiler).
    is_compiled : bool
    """

    def __init__(self, name, inputs, input_names, outputs, output_names, ok, library, spec_digest, options=None):
        self.name = name
        self.function = named_function(name, inputs, input_names, [*outputs, ok], [*output_names, "ok"])
        lib = compile_functions([self.function], library, options, spec_digest=spec_digest)
        self.compiled = lib[name]
        self.is_compiled = lib.compiled
        self.n_out = len(outputs)
        self._single = BufferedFunction(self.compiled)
        self._inputs = self._single._inputs
        self._trigger = self._single._trigger
        self._outputs = self._single.outputs
        self._ok = self._outputs[-1]
        self._shapes = tuple((self.function.nnz_in(i),) for i in range(self.function.n_in()))
        self._fast = _fast_path(self._shapes, self._inputs, self._trigger, self._ok, self._outputs[0])
        self._maps = OrderedDict()

    def single(self, *args):
        """Outputs at one point: the output buffers (``results..., ok``), overwritten by the next call."""
        return self._single(*args)

    def fast(self, *args):
        """The first result at one point, or None to take the checked path.

        Vector arguments that are float64 numpy arrays of the right length (and float scalars
        where the call takes scalars) go straight into the compiled call's buffers; anything else,
        or a call whose flag is 0 (a non-finite input, a pose out of reach, a non-finite result),
        returns None. Set up as ``_fast_path`` for this call's arity.
        """
        return self._fast(*args)

    def _mapped(self, n):
        if n not in self._maps:
            cores = os.cpu_count() or 1
            if n >= THREAD_MIN_ROWS and cores > 1 and n % cores == 0:
                mapped = self.compiled.map(n // cores, "serial").map(cores, "thread", cores)
            else:
                mapped = self.compiled.map(n, "serial")
            self._maps[n] = BufferedFunction(mapped)
            if len(self._maps) > _MAPS:
                self._maps.popitem(last=False)
        self._maps.move_to_end(n)
        return self._maps[n]

    def batch(self, *arrays):
        """Outputs at N points from (N, width) arrays: new (N, width_out) arrays, the last the (N,) flags.

        Rows split over the cores when the batch is long; a length that does not divide evenly runs
        its remainder in a second, serial call.
        """
        n = arrays[0].shape[0]
        cores = os.cpu_count() or 1
        head = n - n % cores if n >= THREAD_MIN_ROWS and cores > 1 else n
        parts = [(0, head)] + ([(head, n)] if head < n else [])
        pieces = []
        for start, stop in parts:
            outs = self._mapped(stop - start)(*[np.ascontiguousarray(a[start:stop], dtype=float).ravel()
                                                for a in arrays])
            pieces.append([o.reshape(stop - start, -1).copy() for o in outs])
        outs = [np.vstack(col) if len(pieces) > 1 else col[0] for col in zip(*pieces)]
        outs[-1] = outs[-1][:, 0]
        return outs
