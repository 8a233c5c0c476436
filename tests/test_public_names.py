"""Every module says what it exports: ``__all__`` lists names the module defines, each importable with ``*``."""

import importlib
import pkgutil

import pytest

import srspm_ctrl

pytestmark = pytest.mark.smoke

_NEEDS_PINOCCHIO = ("srspm_ctrl.testing.pinocchio_twins",)


def _modules():
    for info in pkgutil.walk_packages(srspm_ctrl.__path__, "srspm_ctrl."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_every_module_exports_names_it_defines(name):
    if name in _NEEDS_PINOCCHIO:
        pytest.importorskip("pinocchio")
    module = importlib.import_module(name)
    exported = getattr(module, "__all__", None)
    assert isinstance(exported, (list, tuple)) and all(isinstance(n, str) for n in exported), \
        f"{name} declares no __all__ list"
    assert len(set(exported)) == len(exported), f"{name}: a name listed twice in __all__"
    missing = [n for n in exported if not hasattr(module, n)]
    assert not missing, f"{name}: __all__ names what it does not define: {missing}"
    namespace = {}
    exec(f"from {name} import *", namespace)  # noqa: S102 - what a user's star import gets
    assert set(exported) <= set(namespace)
