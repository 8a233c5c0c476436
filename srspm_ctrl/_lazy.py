"""Public names that import on first use, so that ``srspm-ctrl list`` does not load CasADi (PEP 562)."""

import importlib
import sys

__all__ = ["lazy_exports"]


def lazy_exports(package, exports):
    """``(__getattr__, __dir__)`` for a package whose public names come from its modules on first access.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict
        Public name -> the module (relative, e.g. ``".dynamics.model"``) that defines it.
    """

    def __getattr__(name):
        try:
            target = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(target, package), name)
        setattr(sys.modules[package], name, value)  # the next access is a plain attribute
        return value

    def __dir__():
        return sorted(set(exports) | set(sys.modules[package].__dict__))

    return __getattr__, __dir__
