"""Small helpers around ``casadi.Function``: construction with CSE, operation counts."""

import casadi as ca

import numpy as np

__all__ = ["named_function", "operation_count", "BufferedFunction"]

_NOT_OPERATIONS = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER)


def named_function(name, inputs, in_names, outputs, out_names, *, cse=True):
    """A ``casadi.Function`` with named inputs and outputs, outputs CSE'd by default."""
    outputs = list(outputs)
    if cse:
        outputs = ca.cse(outputs)
    return ca.Function(name, list(inputs), outputs, list(in_names), list(out_names))


def operation_count(function):
    """Number of SX instructions that compute something (not inputs, outputs, constants).

    Parameters
    ----------
    function : casadi.Function
        An SX Function (``function.is_a("SXFunction")``).

    Returns
    -------
    int
        Deterministic for a given CasADi version and expression graph.
    """
    if not function.is_a("SXFunction"):
        function = function.expand()
    return sum(
        1 for k in range(function.n_instructions()) if function.instruction_id(k) not in _NOT_OPERATIONS
    )


class BufferedFunction:
    """Call a ``casadi.Function`` on preallocated numpy buffers (``Function.buffer``).

    A plain call converts every argument to ``DM`` and back (about 20 us); this copies the
    arguments into fixed arrays and triggers the evaluation (well under a microsecond of
    overhead), which matters in loops over a compiled Function.

    Parameters
    ----------
    function : casadi.Function
        Inputs and outputs must be dense.

    Notes
    -----
    The returned arrays are the output buffers themselves: the next call overwrites them,
    so copy what you keep.
    """

    def __init__(self, function):
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"{function.name()}: input {function.name_in(i)} must be dense")
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"{function.name()}: output {function.name_out(i)} must be dense")
        self.function = function
        self._buffer, self._trigger = function.buffer()
        self._inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = tuple(np.zeros(function.nnz_out(i)) for i in range(function.n_out()))
        for i, arr in enumerate(self._inputs):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(arr))

    def __call__(self, *args):
        """Evaluate; returns the output buffers (1-D, column-major), overwritten by the next call."""
        for buf, arg in zip(self._inputs, args):
            buf[:] = np.ravel(arg, order="F")
        self._trigger()
        return self.outputs
