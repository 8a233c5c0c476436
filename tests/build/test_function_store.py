"""The Function store: what a later process loads is what it would have built, under every input it reads."""

import json
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build import codegen, function_store
from srspm_ctrl.build.codegen import CodegenOptions, Recipe, compile_functions
from srspm_ctrl.build.function_store import FunctionStore
from support import HOME, REPO

pytestmark = pytest.mark.smoke
needs_cc = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")


class Counting:
    """A builder that counts its calls: ``x -> scale * sin(x) x'`` (a Function with a real graph)."""

    def __init__(self, scale=2.0):
        self.calls, self.scale = 0, scale

    def __call__(self):
        self.calls += 1
        x = ca.SX.sym("x", 3)
        return ca.Function("f", [x], [self.scale * ca.sin(x) @ x.T], ["x"], ["y"])


def test_a_later_process_loads_the_same_function_without_building_it(tmp_path):
    build = Counting()
    built = FunctionStore("scope", tmp_path).function("f", build)
    later = FunctionStore("scope", tmp_path)  # another process: a new store on the same folder
    loaded = later.function("f", build)
    assert build.calls == 1 and later.hits == 1 and later.misses == 0
    assert loaded.serialize() == built.serialize() == Counting()().serialize()
    x = np.array([0.3, -1.2, 2.0])
    assert np.array_equal(np.asarray(loaded(x)), 2.0 * np.outer(np.sin(x), x))


def test_every_input_of_the_key_builds_again_when_it_changes(tmp_path, monkeypatch):
    build = Counting()
    FunctionStore("scope", tmp_path).function("f", build, parts=[1.0, "a"])
    for scope, label, parts in (("other scope", "f", [1.0, "a"]), ("scope", "g", [1.0, "a"]),
                                ("scope", "f", [1.0 + 1e-15, "a"]), ("scope", "f", [1.0, "b"]),
                                ("scope", "f", [np.array([1.0])])):
        calls = build.calls
        FunctionStore(scope, tmp_path).function(label, build, parts=parts)
        assert build.calls == calls + 1, (scope, label, parts)
    calls = build.calls
    monkeypatch.setattr(function_store, "source_fingerprint", lambda folder: "edited code")
    FunctionStore("scope", tmp_path).function("f", build, parts=[1.0, "a"])
    assert build.calls == calls + 1  # an edit of the package's code is a new store


def test_arrays_in_the_parts_are_keyed_in_full():
    long = np.zeros(5000)
    changed = long.copy()
    changed[2500] = 1e-300  # numpy's repr would print both as the same summary
    store = FunctionStore("scope")
    assert store._path("f", [long]) != store._path("f", [changed])
    with pytest.raises(TypeError, match="plain data"):
        store._path("f", [object()])


def test_a_damaged_entry_is_built_again(tmp_path):
    build = Counting()
    store = FunctionStore("scope", tmp_path)
    store.function("f", build)
    (entry,) = tmp_path.rglob("*.casadi")
    entry.write_text("{not json")
    again = FunctionStore("scope", tmp_path).function("f", build)
    assert build.calls == 2 and float(again(np.ones(3))[0, 0]) == pytest.approx(2 * np.sin(1.0), rel=1e-15)


def test_free_symbols_are_never_stored(tmp_path):
    p = ca.SX.sym("p")

    def build():
        x = ca.SX.sym("x")
        return ca.Function("f", [x], [x * p], {"allow_free": True})

    store = FunctionStore("scope", tmp_path)
    first = store.function("f", build)
    assert first.has_free() and not list(tmp_path.rglob("*.casadi"))
    assert store.function("f", build).free_sx()[0].name() == "p"


def test_the_store_is_off_without_a_scope_or_by_the_environment(tmp_path, monkeypatch):
    build = Counting()
    FunctionStore(None, tmp_path).function("f", build)
    FunctionStore(None, tmp_path).function("f", build)
    monkeypatch.setenv("SRSPM_CTRL_FUNCTION_STORE", "0")
    FunctionStore("scope", tmp_path).function("f", build)
    FunctionStore("scope", tmp_path).function("f", build)
    assert build.calls == 4 and not list(tmp_path.rglob("*.casadi"))


def test_only_the_newest_stores_of_earlier_code_are_kept(tmp_path, monkeypatch):
    for k in range(6):
        monkeypatch.setattr(function_store, "source_fingerprint", lambda folder, k=k: f"code {k}")
        FunctionStore("scope", tmp_path).function("f", Counting())
        os.utime(next((tmp_path / "functions").iterdir()), None)
    kept = list((tmp_path / "functions").iterdir())
    assert len(kept) == function_store.KEPT_FINGERPRINTS + 1


def test_a_model_loaded_from_the_store_computes_what_it_built(tmp_path):
    """Forward and inverse dynamics of a model whose Functions a fresh process loaded: the same numbers, bit for
    bit, as those it built; a parametric model stores nothing."""
    script = (
        "import json, sys, numpy as np, srspm_ctrl as sc\n"
        "m = sc.load_model('rss6')\n"
        "x = np.array(m.mechanism.home) + [0.01, -0.02, 0.01, 0.02, -0.01, 0.03]\n"
        "xd, u = np.linspace(-0.3, 0.4, 6), np.linspace(-20.0, 30.0, 6)\n"
        "tf = m.task_functions\n"
        "out = {'fd': np.asarray(tf['forward_dynamics'](x, xd, u)).ravel().tolist(),\n"
        "       'id': np.asarray(tf['inverse_dynamics'](x, xd, u)).ravel().tolist(),\n"
        "       'hits': m.function_store.hits, 'misses': m.function_store.misses}\n"
        "print(json.dumps(out))\n")
    env = dict(os.environ, SRSPM_CTRL_CACHE=str(tmp_path), PYTHONPATH=str(REPO))
    runs = [json.loads(subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                                      check=True).stdout) for _ in range(2)]
    assert runs[0]["hits"] == 0 and runs[0]["misses"] >= 2
    assert runs[1]["hits"] == runs[0]["misses"] and runs[1]["misses"] == 0
    assert runs[0]["fd"] == runs[1]["fd"] and runs[0]["id"] == runs[1]["id"]
    parametric = sc.load_model("rss6", parameters=["platform.mass"])
    assert not parametric.function_store.active


def test_only_a_class_that_defines_its_law_and_its_parts_is_stored(tmp_path):
    from srspm_ctrl.control.computed_torque import ComputedTorque
    from srspm_ctrl.dynamics.model import Model

    class Scaled(ComputedTorque):  # a law ComputedTorque.law_parts does not describe
        def law(self, reference, x, theta, thetadot, params):
            return 2 * super().law(reference, x, theta, thetadot, params)

    class Gains(ComputedTorque):  # inherits law and law_parts: it could change what the law calls
        pass

    model = Model(sc.load_model("srspm").spec, codegen=CodegenOptions(cache=tmp_path))
    laws = {}
    for cls in (ComputedTorque, Scaled, Gains, ComputedTorque, Scaled, Gains):
        controller = cls()
        controller.model = model
        before = (model.function_store.hits, model.function_store.misses)
        laws.setdefault(cls, []).append(controller._law_function(12))
        laws[cls][-1].hits_misses = (model.function_store.hits - before[0], model.function_store.misses - before[1])
    first, second = (f.hits_misses for f in laws[ComputedTorque])
    assert first[0] == 0 and first[1] >= 2 and second == (1, 0)  # built (with the model's Functions), then loaded
    # the law with the gains loaded each time; the wrapper never looked up (stored, the first would miss it)
    assert [f.hits_misses for f in laws[Scaled]] == [(1, 0), (1, 0)]
    assert [f.hits_misses for f in laws[Gains]] == [(1, 0), (1, 0)]
    args = [HOME, np.zeros(6), np.zeros(6), HOME + 0.001, np.full(6, 0.6), np.zeros(6), np.r_[np.full(6, 400.0),
                                                                                             np.full(6, 40.0)]]
    plain, scaled = (np.asarray(laws[c][-1](*args)).ravel() for c in (ComputedTorque, Scaled))
    assert np.allclose(scaled, 2 * plain, rtol=1e-14, atol=0) and np.abs(plain).max() > 1.0


def test_a_plug_in_law_is_keyed_by_its_package_source(tmp_path, monkeypatch):
    package = tmp_path / "lawpkg"
    package.mkdir()
    (package / "__init__.py").write_text(
        "from srspm_ctrl.control.computed_torque import ComputedTorque\n\n"
        "class Doubled(ComputedTorque):\n"
        "    def law(self, reference, x, theta, thetadot, params):\n"
        "        return 2 * super().law(reference, x, theta, thetadot, params)\n\n"
        "    def law_parts(self):\n"
        "        return [self.settings.space]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import lawpkg
    from srspm_ctrl.build.function_store import plugin_fingerprint, source_fingerprint

    first = plugin_fingerprint(lawpkg.Doubled)
    (package / "__init__.py").write_text((package / "__init__.py").read_text().replace("2 *", "3 *"))
    source_fingerprint.cache_clear()
    assert plugin_fingerprint(lawpkg.Doubled) != first and first != ""
    from srspm_ctrl.control.computed_torque import ComputedTorque
    assert plugin_fingerprint(ComputedTorque) == ""  # the package's own code: in every key already


@needs_cc
def test_a_recipe_is_built_only_when_its_library_is_not_cached(tmp_path):
    build = Counting()
    options = CodegenOptions(mode="on", cache=tmp_path)
    recipe = Recipe(("f",), "the f of Counting(2)", lambda: [build()])
    first = compile_functions(recipe, "recipe_f", options)
    again = compile_functions(Recipe(("f",), "the f of Counting(2)", lambda: [build()]), "recipe_f", options)
    assert build.calls == 1 and again.cached and again.library == first.library
    x = np.array([0.5, 1.5, -2.5])
    assert np.allclose(np.asarray(again["f"](x)), 2.0 * np.outer(np.sin(x), x), rtol=1e-14, atol=0)
    off = compile_functions(Recipe(("f",), "the f of Counting(2)", lambda: [build()]), "recipe_f",
                            CodegenOptions(mode="off"))
    assert build.calls == 2 and not off.compiled
    with pytest.raises(ValueError, match="not \\['g'\\]"):
        compile_functions(Recipe(("g",), "misnamed", lambda: [build()]), "recipe_g", CodegenOptions(mode="off"))


def test_a_run_from_stored_functions_is_the_run_built_from_scratch(tmp_path):
    """The circle tracked with every Function built (store off) and with them loaded (a second run): the same
    series to the last bit."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    series = []
    for k, store in enumerate(("0", "1", "1")):
        out = tmp_path / f"run{k}"
        subprocess.run([sys.executable, "-m", "srspm_ctrl.cli", "run", "circle", "--no-plots", "--quiet", "--out",
                        str(out)], env=dict(env, SRSPM_CTRL_FUNCTION_STORE=store), check=True, capture_output=True)
        with np.load(out / "result.npz") as data:
            series.append({name: data[name] for name in data.files})
    assert series[0].keys() == series[1].keys() == series[2].keys() and len(series[0]) > 5
    for name in series[0]:
        assert np.array_equal(series[0][name], series[1][name], equal_nan=True), name
        assert np.array_equal(series[0][name], series[2][name], equal_nan=True), name


def test_an_entry_is_written_beside_its_place_and_renamed_into_it(tmp_path, monkeypatch):
    """A reader never sees half an entry: the text goes to a temporary file in the entry's own folder (the same
    file system), renamed over the entry in one step."""
    renames = []
    real_replace = os.replace

    def replace(source, target):
        renames.append((os.path.dirname(os.path.abspath(source)), os.path.dirname(os.path.abspath(target))))
        return real_replace(source, target)

    monkeypatch.setattr(function_store.os, "replace", replace)
    FunctionStore("scope", tmp_path).function("f", Counting())
    assert len(renames) == 1 and renames[0][0] == renames[0][1]
    (entry,) = tmp_path.rglob("*.casadi")
    assert not list(tmp_path.rglob("*.part")) and str(entry.parent) == renames[0][1]


def test_the_compiled_selection_tells_caches_apart(tmp_path):
    """Process-wide caches of built loops are keyed on the selection: another cache folder (or the compiler
    switched off) is another loop."""
    a, b = (codegen.selection_key(CodegenOptions(cache=str(tmp_path / name))) for name in ("a", "b"))
    assert a != b and codegen.selection_key(CodegenOptions(mode="off", cache=str(tmp_path / "a"))) != a


@needs_cc
def test_a_cache_folder_that_does_not_exist_yet_is_made_with_its_parents(tmp_path):
    folder = tmp_path / "not" / "yet" / "there"
    build = Counting(3.0)
    compiled = compile_functions([build()], "nested_cache", CodegenOptions(mode="on", cache=str(folder)))
    assert compiled.compiled and compiled.library.parent == folder and compiled.library.exists()


@needs_cc
def test_a_buffered_function_compiles_where_its_options_say(tmp_path):
    from srspm_ctrl.build.codegen import buffered

    fn = Counting(5.0)()
    fast = buffered(fn, "buffered_probe", options=CodegenOptions(mode="on", cache=str(tmp_path)))
    assert ".so" in [p.suffix for p in tmp_path.glob("buffered_probe_*")]
    x = np.array([0.1, 0.2, 0.3])
    expected = (5.0 * np.outer(np.sin(x), x)).ravel(order="F")  # the dense output's buffer, column by column
    assert np.allclose(np.ravel(fast(x)), expected, rtol=1e-14, atol=0)
    off = buffered(fn, "buffered_probe", options=CodegenOptions(mode="off", cache=str(tmp_path / "off")))
    assert not (tmp_path / "off").exists() and np.allclose(np.ravel(off(x)), expected, rtol=1e-14, atol=0)


def test_without_a_compiler_the_virtual_machine_computes_and_says_so_once(tmp_path):
    """A fresh process that finds no compiler (an empty PATH): one warning, the virtual machine's numbers."""
    script = (
        "import json, warnings, casadi as ca, numpy as np\n"
        "from srspm_ctrl.build.codegen import CodegenOptions, compile_functions\n"
        "x = ca.SX.sym('x', 3)\n"
        "f = ca.Function('f', [x], [4.0 * ca.sin(x) @ x.T])\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    libs = [compile_functions([f], 'vm_probe', CodegenOptions(mode='auto')) for _ in range(2)]\n"
        "v = np.array([0.7, -0.1, 0.4])\n"
        "print(json.dumps({'warnings': [str(w.message) for w in caught], 'compiled': [l.compiled for l in libs],\n"
        "                  'value': np.asarray(libs[1]['f'](v)).ravel().tolist()}))\n")
    env = dict(os.environ, PATH="", SRSPM_CTRL_CACHE=str(tmp_path), PYTHONPATH=str(REPO))
    for name in ("SRSPM_CTRL_CC", "CC"):
        env.pop(name, None)
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(report["warnings"]) == 1 and "no C compiler" in report["warnings"][0]
    assert report["compiled"] == [False, False] and not list(tmp_path.glob("*.so"))
    v = np.array([0.7, -0.1, 0.4])
    assert np.allclose(report["value"], (4.0 * np.outer(np.sin(v), v)).ravel(), rtol=1e-15)


def test_a_store_grown_past_its_limit_keeps_its_most_recently_used_half(tmp_path, monkeypatch):
    monkeypatch.setattr(function_store, "_TRIMMED", set())
    monkeypatch.setattr(function_store, "MAX_STORE_BYTES", 10**12)  # no trimming while the entries are made
    store = FunctionStore("scope", tmp_path)
    paths = []
    for k in range(8):
        store.function("f", Counting(float(k + 1)), parts=[k])
        paths.append(store._path("f", [k]))
    for age, path in enumerate(paths):  # entry k last used k hours ago ...
        os.utime(path, (1e9 - 3600 * age, 1e9 - 3600 * age))
    FunctionStore("scope", tmp_path).function("f", Counting(8.0), parts=[7])  # ... but the oldest is used now
    newest = {paths[0].name, paths[1].name, paths[7].name}
    keep_bytes = sum(paths[k].stat().st_size for k in (0, 1, 7))
    function_store._trim(paths[0].parent, 2 * keep_bytes + 1)  # over the limit: down to half of it
    kept = {p.name for p in tmp_path.rglob("*.casadi")}
    assert kept == newest  # the recently used ones stay, the least recently used go first
    function_store._trim(paths[0].parent, 10**9)  # under the limit: nothing goes
    assert {p.name for p in tmp_path.rglob("*.casadi")} == newest


def test_the_first_write_of_a_process_trims_a_store_past_its_limit(tmp_path, monkeypatch):
    """Entries written while the limit is large, then a new process (nothing checked yet) under a limit of three
    entries' bytes writes one more: the store is trimmed to half the limit, the new entry kept."""
    monkeypatch.setattr(function_store, "_TRIMMED", set())
    monkeypatch.setattr(function_store, "MAX_STORE_BYTES", 10**12)
    for k in range(6):
        FunctionStore("scope", tmp_path).function("f", Counting(float(k + 1)), parts=[k])
    sizes = [p.stat().st_size for p in tmp_path.rglob("*.casadi")]
    monkeypatch.setattr(function_store, "_TRIMMED", set())  # another process
    monkeypatch.setattr(function_store, "MAX_STORE_BYTES", 3 * max(sizes))
    store = FunctionStore("scope", tmp_path)
    store.function("f", Counting(9.0), parts=[9])
    left = list(tmp_path.rglob("*.casadi"))
    assert sum(p.stat().st_size for p in left) <= 3 * max(sizes) // 2 and store._path("f", [9]) in left
