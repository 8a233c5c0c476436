"""Small helpers around ``casadi.Function``: construction with CSE, operation counts."""

import casadi as ca

__all__ = ["named_function", "operation_count"]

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
