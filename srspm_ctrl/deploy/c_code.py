"""What an export, its harness and its build targets share: the C templates, C literals, names and flags.

The C the exports write around CasADi's generated code lives in ``templates/*.in`` (package data), read with
:func:`template`: Python format strings (``{name}``, with ``{{`` and ``}}`` for C's braces), and a line
``@include FILE`` stands for that file's text (the pieces the controller APIs share).
"""

import functools
from pathlib import Path

import casadi as ca
import numpy as np

from ..build.codegen import DEFAULT_FLAGS
from ..errors import InputError

__all__ = ["template", "renamed", "c_literal", "c_identifier", "PRECISIONS", "MANIFEST", "DAQP_SETTINGS", "DAQP_SOURCES",
           "DAQP_WARNINGS", "HOST_FLAGS"]

TEMPLATES = Path(__file__).with_name("templates")

PRECISIONS = ("double", "single")
MANIFEST = "controller.json"
"""The file that describes an export (what was exported, its sizes, its control period)."""


def c_identifier(text):
    """``text`` made a C identifier: every character but ASCII letters and digits an underscore, and ``c_`` in
    front unless it starts with a letter (``rss6-bench`` -> ``rss6_bench``, ``6dof`` -> ``c_6dof``).

    >>> c_identifier("hexsim 2.0"), c_identifier("3rps")
    ('hexsim_2_0', 'c_3rps')
    """
    safe = "".join(c if c.isalnum() and c.isascii() else "_" for c in text)
    return safe if safe[:1].isalpha() else f"c_{safe}"


@functools.lru_cache(maxsize=None)
def template(name):
    """The text of ``templates/NAME`` with its ``@include FILE`` lines replaced by those files' texts."""
    out = []
    for line in (TEMPLATES / name).read_text().splitlines(keepends=True):
        if line.startswith("@include "):
            out.append(template(line.split(None, 1)[1].strip()))
        else:
            out.append(line)
    return "".join(out)


DAQP_SETTINGS = {
    "double": {},  # DAQP's defaults, as in the Python run
    # single: each at least ten float epsilons (1.19e-7) of DAQP's scaled, unit-size rows; DAQP's double defaults
    # (1e-11 for a singular pivot, 1e-12 for a multiplier's sign, 1e-14 for progress) sit below float's
    # round-off, where a singular working set passes as regular and fills the step with Inf and NaN
    "single": {"primal_tol": 1e-5, "dual_tol": 1e-6, "zero_tol": 1e-5, "progress_tol": 1e-6, "pivot_tol": 1e-4},
}
"""DAQP's tolerances per precision (``DAQPSettings`` fields), set in ``NAME_init``."""

DAQP_SOURCES = ("api", "auxiliary", "bnb", "daqp", "daqp_prox", "factorization", "utils")
"""The DAQP 0.5.1 C sources an export compiles (vendored in ``srspm_ctrl/deploy/daqp``, MIT licence)."""

DAQP_WARNINGS = "-Wno-unused-parameter"
"""The one warning DAQP 0.5.1's sources raise under ``-Wall -Wextra`` (``setup_daqp``'s ``setup_time`` without
profiling), silenced for the solver's files only."""


HOST_FLAGS = DEFAULT_FLAGS
"""The optimisation flags of a host build (the Makefile's default ``CFLAGS``, with the warnings), the project's own
compiled Functions': ``-O3 -march=native -fno-math-errno``. ``-march=native`` builds for the processor that runs
``make``: for a library that runs on another one, ``make CFLAGS="-O3 -fno-math-errno"`` (the MPC's step then
takes about a sixth longer here)."""


def renamed(fn, name, names_in=None, names_out=None):
    """``fn`` as a Function called ``name`` (its C symbol), outputs dense."""
    inputs = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outputs = fn(*inputs)
    outputs = outputs if isinstance(outputs, (list, tuple)) else [outputs]
    return ca.Function(name, inputs, [ca.densify(o) for o in outputs], names_in or fn.name_in(),
                       names_out or fn.name_out())


def c_literal(values, precision):
    """C initialisers of numbers (infinite ones, e.g. an absent limit, as the largest finite value of the type)."""
    suffix = "f" if precision == "single" else ""
    big = "3.4028234663852886e+38" if precision == "single" else "1.7976931348623157e+308"

    def one(v):
        v = float(v)
        if np.isnan(v):
            raise InputError("the controller's parameters hold NaN", argument="controller")
        return (f"{'-' if v < 0 else ''}{big}" if np.isinf(v) else repr(v)) + suffix

    return ", ".join(one(v) for v in values) or "0"
