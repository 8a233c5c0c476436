"""Small helpers around ``casadi.Function``: construction with CSE, operation counts."""

import casadi as ca

import numpy as np

__all__ = ["named_function", "operation_count", "BufferedFunction", "structured_solve"]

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
            kind = arg.__class__
            if kind is float or kind is int:
                buf[0] = arg
            elif kind is np.ndarray and arg.ndim == 1:
                buf[:] = arg
            else:  # matrices go in column-major order, as CasADi stores them
                buf[:] = np.ravel(arg, order="F")
        self._trigger()
        return self.outputs


def _components(sparsity):
    """Independent square blocks of a sparse matrix: lists of (rows, cols) of its connected components."""
    n = sparsity.size1()
    parent = list(range(n + sparsity.size2()))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for r, c in zip(*sparsity.get_triplet()):
        parent[find(r)] = find(n + c)
    groups = {}
    for r in range(n):
        groups.setdefault(find(r), ([], []))[0].append(r)
    for c in range(sparsity.size2()):
        groups.setdefault(find(n + c), ([], []))[1].append(c)
    return list(groups.values())


def _small_inverse(a):
    """Inverse of a 1x1, 2x2 or 3x3 SX matrix by the adjugate (a dozen operations per entry at most)."""
    k = a.size1()
    if k == 1:
        return 1 / a
    if k == 2:
        return ca.vertcat(ca.horzcat(a[1, 1], -a[0, 1]), ca.horzcat(-a[1, 0], a[0, 0])) / (
            a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0])
    cof = [[a[(i + 1) % 3, (j + 1) % 3] * a[(i + 2) % 3, (j + 2) % 3]
            - a[(i + 1) % 3, (j + 2) % 3] * a[(i + 2) % 3, (j + 1) % 3] for j in range(3)] for i in range(3)]
    det = a[0, 0] * cof[0][0] + a[0, 1] * cof[0][1] + a[0, 2] * cof[0][2]
    return ca.vertcat(*[ca.horzcat(*[cof[j][i] for j in range(3)]) for i in range(3)]) * (1 / det)


def structured_solve(a, b):
    """``a \\ b`` for sparse SX ``a`` that splits into independent blocks (e.g. one per leg).

    Each block up to 3 x 3 is inverted by its adjugate, larger ones by ``casadi.solve``; a
    matrix that does not split is solved whole. Exact in exact arithmetic; for the
    well-conditioned small blocks of a loop-closure Jacobian away from singularities, as
    accurate as the general solve (the tests compare both with Pinocchio).

    Parameters
    ----------
    a : (n, n) SX
    b : (n, k) SX

    Returns
    -------
    (n, k) SX
    """
    parts = _components(a.sparsity())
    if len(parts) == 1 or any(len(r) != len(c) for r, c in parts):
        return ca.solve(a, b)
    out = ca.SX(a.size2(), b.size2())
    for rows, cols in parts:
        block = a[rows, cols]
        rhs = b[rows, :]
        out[cols, :] = _small_inverse(block) @ rhs if len(rows) <= 3 else ca.solve(block, rhs)
    return out
