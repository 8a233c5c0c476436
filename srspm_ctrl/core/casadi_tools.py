"""Small helpers around ``casadi.Function``: construction with CSE, operation counts."""

from collections.abc import Mapping

import casadi as ca
import numpy as np

__all__ = ["named_function", "LazyFunctions", "operation_count", "BufferedFunction", "ChunkedFunction", "structured_solve",
           "pivot_order", "StaticLU",
           "PivotingSolve", "LeastSquaresSolve", "dense_solver", "normal_solve", "lu_growth", "robust_pivot_order"]

_NOT_OPERATIONS = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER)


def named_function(name, inputs, in_names, outputs, out_names, *, cse=True, allow_free=False):
    """A ``casadi.Function`` with named inputs and outputs, outputs CSE'd by default.

    ``allow_free`` lets the outputs hold symbols that are not inputs: a parametric model's runtime
    parameters, which become inputs only in the Functions built on top (see
    :class:`~srspm_ctrl.spec.model_spec.ParametricSpec`).
    """
    outputs = list(outputs)
    if cse:
        outputs = ca.cse(outputs)
    options = {"allow_free": True} if allow_free else {}
    return ca.Function(name, list(inputs), outputs, list(in_names), list(out_names), options)


class LazyFunctions(Mapping):
    """A read-only mapping of named Functions, each built (and CSE'd) on first access.

    Building a Function runs common-subexpression elimination over its whole graph, which
    for a mapped model costs tens of milliseconds per Function; a run touches a handful of
    them, so none is built before it is asked for.

    Parameters
    ----------
    builders : dict of str -> callable
        ``name -> builder()`` returning the ``casadi.Function``.
    store : FunctionStore, optional
        Where a Function built by an earlier process is loaded from, under ``prefix + name``
        (:class:`~srspm_ctrl.build.function_store.FunctionStore`): every builder must depend on the
        store's scope alone.
    prefix : str
        The labels' common start in ``store``.
    """

    def __init__(self, builders, store=None, prefix=""):
        self._builders = dict(builders)
        self._built = {}
        self._store = store
        self._prefix = prefix

    def __getitem__(self, name):
        if name not in self._built:
            if name not in self._builders:
                raise KeyError(f"no Function {name!r}; known: {sorted(self._builders)}")
            build = self._builders[name]
            self._built[name] = build() if self._store is None else self._store.function(self._prefix + name, build)
        return self._built[name]

    def __iter__(self):
        return iter(self._builders)

    def __len__(self):
        return len(self._builders)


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
        self._maps = {}
        for i, arr in enumerate(self._inputs):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(arr))

    def __call__(self, *args):
        """Evaluate; returns the output buffers (1-D, column-major), overwritten by the next call.

        Arguments are copied with numpy assignment (a vector or a scalar fills its buffer by
        broadcasting); a matrix argument goes in column-major order, as CasADi stores it.
        """
        for buf, arg in zip(self._inputs, args):
            try:
                buf[...] = arg  # the fast path: 1-D arrays and scalars (about 75 ns)
            except ValueError:
                buf[...] = (arg.full() if isinstance(arg, ca.DM) else np.asarray(arg)).ravel(order="F")
        self._trigger()
        return self.outputs

    def batch(self, *args):
        """Evaluate at ``N`` points in one call (the Function mapped serially, no Python loop).

        Parameters
        ----------
        *args : (N, nnz_in_i) arrays
            One row per point (matrix inputs column-major, as in ``__call__``).

        Returns
        -------
        tuple of (N, nnz_out_i) ndarray
            New arrays (not the call buffers).
        """
        n = len(args[0])
        if n not in self._maps:
            self._maps[n] = BufferedFunction(self.function.map(n, "serial"))
        # an (nnz, N) column-major CasADi matrix is an (N, nnz) C-order array: no transposes
        outs = self._maps[n](*[np.ascontiguousarray(a, dtype=float).ravel() for a in args])
        return tuple(o.reshape(n, -1).copy() for o in outs)


class ChunkedFunction:
    """A one-point ``casadi.Function`` over any number of points, in mapped chunks of a fixed size.

    One mapped Function of ``chunk`` points is built once (on ``threads`` threads) and called on numpy
    buffers; the last chunk is padded with its last point. Building a map per batch size costs tens of
    milliseconds, converting ``DM`` results to numpy as much again: this does neither.

    Parameters
    ----------
    function : casadi.Function
        Dense inputs and outputs, one point.
    chunk : int
    threads : int
    """

    def __init__(self, function, chunk=256, threads=1):
        self.function, self.chunk = function, int(chunk)
        mapped = function.map(self.chunk, "thread", int(threads)) if threads > 1 else function.map(self.chunk)
        self._call = BufferedFunction(mapped)
        self.sizes_in = [function.nnz_in(i) for i in range(function.n_in())]
        self.sizes_out = [function.nnz_out(i) for i in range(function.n_out())]

    def __call__(self, *args, by_entry=False):
        """The outputs at N points.

        Parameters
        ----------
        *args : (N, nnz_in_i) arrays, or (nnz_in_i,) for one value at every point
        by_entry : bool
            Return each output as (nnz_out_i, N) (one row per entry) instead of (N, nnz_out_i).

        Returns
        -------
        list of ndarray
        """
        rows = [np.asarray(a, dtype=float) for a in args]
        n = max(len(a) for a, size in zip(rows, self.sizes_in) if a.ndim == 2) if any(a.ndim == 2 for a in rows) \
            else 1
        rows = [a.reshape(-1, size) if a.ndim == 2 else np.broadcast_to(a.reshape(1, size), (n, size))
                for a, size in zip(rows, self.sizes_in)]
        outs = [np.empty((size, n)) for size in self.sizes_out]
        chunk = self.chunk
        for start in range(0, n, chunk):
            parts = [a[start:start + chunk] for a in rows]
            k = len(parts[0])
            if k < chunk:
                parts = [np.vstack([p, np.repeat(p[-1:], chunk - k, axis=0)]) for p in parts]
            res = self._call(*[np.ascontiguousarray(p).ravel() for p in parts])
            for out, r, size in zip(outs, res, self.sizes_out):
                out[:, start:start + k] = r.reshape(chunk, size)[:k].T
        return outs if by_entry else [o.T for o in outs]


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


def pivot_order(value):
    """Row and column orders of Gaussian elimination with complete pivoting on a numeric matrix.

    Parameters
    ----------
    value : (n, n) array
        The matrix at one point (e.g. an actuator Jacobian at one pose).

    Returns
    -------
    rows, cols : tuple of int
        Permutations such that eliminating ``a[rows][:, cols]`` in natural order picks the
        largest remaining entry as each pivot, for this matrix.

    Raises
    ------
    ValueError
        The matrix is singular (a zero pivot).
    """
    a = np.array(value, dtype=float)
    n = a.shape[0]
    if a.shape != (n, n):
        raise ValueError(f"pivot_order needs a square matrix, got shape {a.shape}")
    rows, cols = list(range(n)), list(range(n))
    scale = np.max(np.abs(a)) if a.size else 0.0
    for k in range(n):
        sub = np.abs(a[k:, k:])
        i, j = np.unravel_index(np.argmax(sub), sub.shape)
        i, j = i + k, j + k
        if not sub[i - k, j - k] > 1e-12 * scale:
            raise ValueError("pivot_order: the reference matrix is singular")
        a[[k, i], :] = a[[i, k], :]
        a[:, [k, j]] = a[:, [j, k]]
        rows[k], rows[i] = rows[i], rows[k]
        cols[k], cols[j] = cols[j], cols[k]
        a[k + 1:, k:] -= np.outer(a[k + 1:, k] / a[k, k], a[k, k:])
    return tuple(rows), tuple(cols)


def lu_growth(stack, rows, cols):
    """Growth factors of Gaussian elimination without pivoting in a fixed order, for a stack of matrices.

    Parameters
    ----------
    stack : (N, n, n) array
    rows, cols : sequence of int
        Elimination order (as for :class:`StaticLU`).

    Returns
    -------
    (N,) ndarray
        ``max |U^(k)| / max |A|`` over the elimination stages: 1 is ideal, large means the
        fixed order loses accuracy on that matrix (inf for a zero pivot).
    """
    a = np.array(stack, dtype=float)[:, list(rows)][:, :, list(cols)]
    n = a.shape[1]
    scale = np.max(np.abs(a), axis=(1, 2))
    peak = scale.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(n - 1):
            factors = a[:, k + 1:, k] / a[:, k:k + 1, k]
            a[:, k + 1:, k:] -= factors[:, :, None] * a[:, k:k + 1, k:]
            peak = np.maximum(peak, np.max(np.abs(a[:, k + 1:, k + 1:]), axis=(1, 2)))
        growth = peak / scale
    return np.where(np.isfinite(growth), growth, np.inf)


def robust_pivot_order(stack, candidates=128):
    """The pivot order with the smallest worst-case growth over a stack of matrices.

    Candidates are the complete-pivoting orders (:func:`pivot_order`) of up to ``candidates``
    matrices spread over the stack; the one whose largest :func:`lu_growth` over the whole
    stack is smallest wins.

    Parameters
    ----------
    stack : (N, n, n) array
        The matrix at sample points (e.g. an actuator Jacobian over a workspace).
    candidates : int
        How many of the matrices propose an order.

    Returns
    -------
    (rows, cols) : tuple of tuple of int
    worst_growth : float
        Its largest growth factor over the stack.
    """
    orders = set()
    for matrix in stack[:: max(1, -(-len(stack) // candidates))]:
        try:
            orders.add(pivot_order(matrix))
        except ValueError:
            continue
    if not orders:
        raise ValueError("robust_pivot_order: every proposing matrix is singular")
    scored = sorted((float(np.max(lu_growth(stack, *order))), order) for order in orders)
    return scored[0][1], scored[0][0]


class StaticLU:
    """LU factors of a symbolic square matrix with the pivot order fixed in advance.

    ``a[rows][:, cols] = L U`` with unit lower ``L``, eliminated in a fixed order
    (:func:`robust_pivot_order`) without pivoting at run time. A fixed order can lose digits
    where its pivots shrink (growth); one step of iterative refinement on the residual
    ``b - a x`` (the default) restores a backward error at round-off, as a pivoting solver
    has (measured across each workspace: at most 7e-16 with the step, 3.5e-12 without).
    Dense 6 x 6: 191 operations, 335 with the step, against 555 for ``casadi.solve``'s
    symbolic QR. One factorisation serves ``a \\ b`` and ``a' \\ b``.

    Parameters
    ----------
    a : (n, n) SX
    rows, cols : sequence of int
        Pivot order, from :func:`robust_pivot_order` or :func:`pivot_order`.
    """

    def __init__(self, a, rows, cols):
        n = a.size1()
        self.a = a
        self.n, self.rows, self.cols = n, tuple(rows), tuple(cols)
        u = [[a[self.rows[i], self.cols[j]] for j in range(n)] for i in range(n)]
        lower = [[None] * n for _ in range(n)]
        self._inverse_pivot = [None] * n
        for k in range(n):
            self._inverse_pivot[k] = 1 / u[k][k]
            for i in range(k + 1, n):
                lower[i][k] = u[i][k] * self._inverse_pivot[k]
                for j in range(k + 1, n):
                    u[i][j] = u[i][j] - lower[i][k] * u[k][j]
        self._lower, self._upper = lower, u

    def solve(self, b, refine=True):
        """``a \\ b`` for a vector ``b`` (n,), SX (n,); ``refine``: one step of iterative refinement."""
        x = self._substitute(b)
        return x + self._substitute(b - self.a @ x) if refine else x

    def solve_transposed(self, b, refine=True):
        """``a' \\ b`` for a vector ``b`` (n,), SX (n,); ``refine``: one step of iterative refinement."""
        x = self._substitute_transposed(b)
        return x + self._substitute_transposed(b - self.a.T @ x) if refine else x

    def _substitute(self, b):
        """``U \\ (L \\ b)`` in the pivot order."""
        n, low, up, inv = self.n, self._lower, self._upper, self._inverse_pivot
        y = [b[r] for r in self.rows]
        for i in range(n):
            for k in range(i):
                y[i] = y[i] - low[i][k] * y[k]
        z = [None] * n
        for i in reversed(range(n)):
            acc = y[i]
            for j in range(i + 1, n):
                acc = acc - up[i][j] * z[j]
            z[i] = acc * inv[i]
        out = [None] * n
        for j, c in enumerate(self.cols):
            out[c] = z[j]
        return ca.vertcat(*out)

    def _substitute_transposed(self, b):
        """``L' \\ (U' \\ b)`` in the pivot order."""
        n, low, up, inv = self.n, self._lower, self._upper, self._inverse_pivot
        y = [b[c] for c in self.cols]
        for i in range(n):
            acc = y[i]
            for k in range(i):
                acc = acc - up[k][i] * y[k]
            y[i] = acc * inv[i]
        for i in reversed(range(n)):
            for j in range(i + 1, n):
                y[i] = y[i] - low[j][i] * y[j]
        out = [None] * n
        for i, r in enumerate(self.rows):
            out[r] = y[i]
        return ca.vertcat(*out)


class PivotingSolve:
    """The interface of :class:`StaticLU` on ``casadi.solve`` (symbolic QR, no pivot order needed).

    Parameters
    ----------
    a : (n, n) SX
    """

    def __init__(self, a):
        self.a = a

    def solve(self, b, refine=True):
        """``a \\ b``, SX (n,); ``refine`` is accepted for the interface (QR needs none)."""
        return ca.solve(self.a, b)

    def solve_transposed(self, b, refine=True):
        """``a' \\ b``, SX (n,); ``refine`` as in :meth:`solve`."""
        return ca.solve(self.a.T, b)


class LeastSquaresSolve:
    """The interface of :class:`StaticLU` for a tall SX ``a`` (m, n), m > n, of full column rank.

    ``solve(b)`` is the least-squares solution ``argmin |a x - b|`` = ``(a' a)^-1 a' b``, and
    ``solve_transposed(f)`` the solution of the underdetermined ``a' y = f`` of least weighted norm
    ``y' W y`` (``W = diag(weights)``): ``y = W^-1 a (a' W^-1 a)^-1 f``. Both by a Cholesky
    factorisation of the (n, n) normal matrix, symmetric positive definite, which needs no pivoting.

    Parameters
    ----------
    a : (m, n) SX
    weights : (m,) array, optional
        Positive weights of :meth:`solve_transposed`'s norm (default all 1).
    """

    def __init__(self, a, weights=None):
        self.a = a
        self.inverse_weights = None if weights is None else ca.DM(1.0 / np.asarray(weights, dtype=float).ravel())

    def _scaled(self):
        """``W^-1 a``, (m, n) SX."""
        return self.a if self.inverse_weights is None else ca.diag(self.inverse_weights) @ self.a

    def solve(self, b, refine=True):
        """``argmin |a x - b|``, (n,) SX or MX; ``refine`` is accepted for the interface."""
        return normal_solve(self.a.T @ self.a, self.a.T @ b)

    def solve_transposed(self, b, refine=True):
        """The ``y`` of least ``y' W y`` with ``a' y = b``, (m,) SX or MX; ``refine`` as in :meth:`solve`."""
        scaled = self._scaled()
        return scaled @ normal_solve(self.a.T @ scaled, b)


def normal_solve(matrix, rhs):
    """``matrix \\ rhs`` for a symmetric positive definite ``matrix`` by Cholesky (SX; on MX through an SX
    Function of the same sizes, so that generated code needs no linear-solver plugin)."""
    if isinstance(matrix, ca.MX):
        a, b = ca.SX.sym("a", matrix.sparsity()), ca.SX.sym("b", rhs.sparsity())
        return ca.Function("normal_solve", [a, b], [normal_solve(a, b)])(matrix, rhs)
    factor = ca.chol(matrix)
    return ca.solve(factor, ca.solve(factor.T, rhs))


def dense_solver(a, pivots=None, weights=None):
    """A solver of the SX ``a``: square, :class:`StaticLU` with ``pivots`` (rows, cols), else
    :class:`PivotingSolve`; tall (more rows than columns), :class:`LeastSquaresSolve` with ``weights``."""
    if a.size1() > a.size2():
        return LeastSquaresSolve(a, weights)
    return PivotingSolve(a) if pivots is None else StaticLU(a, *pivots)
