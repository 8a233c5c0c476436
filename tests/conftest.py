"""Shared fixtures of the whole suite (the tests live in folders by package; shared constants and helpers
are in ``support.py``). The shipped models are built once per test session.
"""

import pytest

import srspm_ctrl as sc


@pytest.fixture(scope="session")
def srspm():
    return sc.load_model("srspm")


@pytest.fixture(autouse=True)
def _no_plugin_left_registered():
    """Every test leaves the registries as it found them (a test that registers a plug-in unregisters it)."""
    from srspm_ctrl import plugins

    registries = (plugins.mechanisms, plugins.controllers, plugins.trajectories, plugins.scenario_kinds)
    before = [set(r.registered_at_run_time()) for r in registries]
    yield
    leaked = {r.what: sorted(set(r.registered_at_run_time()) - b) for r, b in zip(registries, before)}
    for registry, names in zip(registries, leaked.values()):
        for name in names:
            registry.unregister(name)
    leaked = {k: v for k, v in leaked.items() if v}
    assert not leaked, f"the test left plug-ins registered: {leaked}"

