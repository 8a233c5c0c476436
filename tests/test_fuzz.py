"""Property-based hunting for input-handling defects (hypothesis).

Mutated shipped model and scenario files (keys deleted, added or renamed; values replaced by wrong
types, extreme and non-finite numbers; garbage bytes, deep nesting, alias bombs) go through
``srspm-ctrl validate`` and, when valid, ``srspm-ctrl run``; random arguments go through the Python
API. The properties: never a traceback, never an internal error, a refusal is one line naming a
key (or the file's defect), ``validate``'s verdict predicts ``run``'s, a completed run's summary
holds no null where a number belongs, and the API answers with finite numbers or a project error.

The default suite runs a few hundred examples on short horizons; ``-m slow`` runs thousands.
"""

import contextlib
import copy
import io
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.errors import SrspmError
from srspm_ctrl.spec import list_resources, load_yaml, model_search_path, scenario_search_path

FAST = settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck), derandomize=False)
SLOW = settings(max_examples=1500, deadline=None, suppress_health_check=list(HealthCheck))
RUN_FAST = settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
RUN_SLOW = settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))

FILE_DEFECTS = ("malformed YAML", "refused YAML", "not UTF-8", "mapping", "not a text file", "empty")
SHORT = {"duration": 0.02, "output_steps": 4, "samples": 11}  # short horizons for the runs


def _shortened(data):
    data = copy.deepcopy(data)
    for key, value in SHORT.items():
        if key in data and data[key] is not None:
            data[key] = value
    if data.get("kind") == "inverse_dynamics":
        data.setdefault("outputs", {})["plots"] = False
    return data


def _bases():
    out = {}
    for name, path in sorted(list_resources(scenario_search_path()).items()):
        out[f"scenario:{name}"] = _shortened(load_yaml(path))
    for name, path in sorted(list_resources(model_search_path()).items()):
        out[f"model:{name}"] = load_yaml(path)
    return out


BASES = _bases()


def _paths(data, prefix=()):
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for key, value in data.items():
            out += _paths(value, prefix + (key,))
    return out


HOSTILE = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.sampled_from([10**400, -10**400, 10**20, 0, -1]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e300, -1e300, 1e-300, 5e-324, 1e12]),
    st.text(max_size=12), st.sampled_from(["x" * 400, "../../etc", "/abs", "inf", "nan", "1e400", ""]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
    st.lists(st.integers(-3, 3), min_size=6, max_size=6), st.lists(st.floats(-2, 2), min_size=3, max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3), st.builds(lambda: [[[[[1]]]]]), st.builds(dict),
)  # builds, not just: a mutation may write into the drawn value, which must not be shared between examples


@st.composite
def mutated(draw):
    """A shipped file's content with one to three mutations, and what it is."""
    label = draw(st.sampled_from(sorted(BASES)))
    data = copy.deepcopy(BASES[label])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths)) if paths else ()
        action = draw(st.sampled_from(["delete", "replace", "replace", "scale", "scale", "add", "rename"]))
        parent = data
        for part in path[:-1]:
            parent = parent[part]
        if not path or not isinstance(parent, dict):
            continue
        leaf = path[-1]
        if action == "delete":
            parent.pop(leaf, None)
        elif action == "replace":
            parent[leaf] = draw(HOSTILE)
        elif action == "scale":  # a plausible number that is wrong by a factor: these often validate and run
            factor = draw(st.sampled_from([0.0, -1.0, 0.5, 2.0, 1e-3, 1e3, 1.01]))
            value = parent[leaf]
            try:  # an earlier mutation may have put an integer no float can hold here
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    parent[leaf] = value * factor
                elif isinstance(value, list) and value and all(isinstance(v, (int, float)) for v in value):
                    parent[leaf] = [v * factor for v in value]
            except OverflowError:
                pass
        elif action == "add":
            target = parent[leaf] if isinstance(parent.get(leaf), dict) else parent
            target[draw(st.sampled_from(["extra", "typo_key", "1", "kind", "type"]))] = draw(HOSTILE)
        else:
            parent[str(leaf) + "_x"] = parent.pop(leaf)
    return label, data


def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _dump(data, folder):
    path = Path(folder) / "input.yaml"
    try:
        path.write_text(yaml.safe_dump(data, allow_unicode=True))
    except (yaml.YAMLError, ValueError, OverflowError):
        path.write_text(json.dumps(data, default=str))  # JSON is YAML
    return path


def check_refusal(code, err):
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        assert "key '" in err or any(word in err for word in FILE_DEFECTS), err
        assert len(err) < 800, err


def _validate_example(example):
    _, data = example
    with tempfile.TemporaryDirectory() as folder:
        path = _dump(data, folder)
        code, _, err = cli("validate", path)
        check_refusal(code, err)


def _run_example(example):
    label, data = example
    with tempfile.TemporaryDirectory() as folder:
        path = _dump(data, folder)
        verdict, _, err = cli("validate", path)
        check_refusal(verdict, err)
        if not label.startswith("scenario:") or verdict != 0:
            if label.startswith("scenario:"):  # refused by validate: refused by run too, before anything runs
                code, _, run_err = cli("run", path, "--out", Path(folder) / "out", "--quiet", "--no-plots")
                assert code == 2 and not (Path(folder) / "out").exists(), run_err
            return
        spec = sc.load_scenario(path)
        if (spec.kind_object().duration(spec) or 0.0) > 0.05:
            return  # valid but long: validation is what this property is about
        code, _, run_err = cli("run", path, "--out", Path(folder) / "out", "--quiet", "--no-plots")
        assert code in (0, 1), run_err
        assert "Traceback" not in run_err and "internal error" not in run_err, run_err
        summary = json.loads((Path(folder) / "out" / "summary.json").read_text())
        assert summary["status"] in ("completed", "stopped", "failed")
        if summary["status"] == "completed":
            assert code == 0 and not summary.get("non_finite"), summary


@pytest.fixture(autouse=True)
def _virtual_machine(monkeypatch):
    # mutated models and trajectories are new C sources: compiling each would take seconds
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "off")
    monkeypatch.setattr("warnings.warn", lambda *a, **k: None)


@FAST
@given(mutated())
def test_mutated_files_validate_or_are_refused_by_key(example):
    _validate_example(example)


@RUN_FAST
@given(mutated())
def test_validate_predicts_run(example):
    _run_example(example)


@pytest.mark.slow
@SLOW
@given(mutated())
def test_mutated_files_validate_or_are_refused_by_key_long(example):
    _validate_example(example)


@pytest.mark.slow
@RUN_SLOW
@given(mutated())
def test_validate_predicts_run_long(example):
    _run_example(example)


@st.composite
def garbled(draw):
    """The bytes of a shipped file with garbage spliced in, or YAML built to hurt a parser."""
    label = draw(st.sampled_from(sorted(BASES)))
    text = yaml.safe_dump(BASES[label]).encode()
    kind = draw(st.sampled_from(["bytes", "deep", "aliases", "key", "truncate"]))
    if kind == "bytes":
        at = draw(st.integers(0, len(text)))
        return text[:at] + draw(st.binary(min_size=1, max_size=20)) + text[at:]
    if kind == "deep":
        depth = draw(st.integers(10, 2000))
        return text + b"extra: " + b"[" * depth + b"]" * depth + b"\n"
    if kind == "aliases":
        width = draw(st.integers(2, 12))
        lines = [b"a0: &a0 [1]"] + [b"a%d: &a%d [" % (i, i) + b", ".join([b"*a%d" % (i - 1)] * width) + b"]"
                                    for i in range(1, draw(st.integers(2, 9)))]
        return text + b"\n".join(lines) + b"\n"
    if kind == "key":
        return text + draw(st.sampled_from([b"? [1, 2]\n: 3\n", b"{a: 1}: 2\n", b"[x]: y\n"]))
    return text[: draw(st.integers(0, len(text)))]


@FAST
@given(garbled())
def test_garbled_bytes_are_refused_in_one_line(raw):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "input.yaml"
        path.write_bytes(raw)
        check_refusal(*cli("validate", path)[::2])


ARGUMENT = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=6, max_size=6).map(np.array),
    st.lists(st.floats(-3, 3), min_size=6, max_size=6).map(np.array),
    st.lists(st.floats(-1e6, 1e6), min_size=6, max_size=6).map(np.array),
    st.lists(st.floats(-1, 1), min_size=0, max_size=9), st.none(), st.text(max_size=6), st.booleans(),
    st.integers(-5, 5), st.builds(lambda: {"a": 1}), st.builds(lambda: np.zeros((3, 6))),
    st.builds(lambda: np.zeros((2, 2, 6))), st.builds(lambda: np.zeros(6, dtype=complex)), st.builds(lambda: [None] * 6),
    st.builds(lambda: np.array([1e300] * 6)),
)


@pytest.fixture(scope="module")
def api_model():
    return sc.load_model("srspm")


@FAST
@given(st.sampled_from(["forward_dynamics", "inverse_dynamics", "energy", "inverse_kinematics",
                        "forward_kinematics"]), st.lists(ARGUMENT, min_size=3, max_size=3))
def test_api_answers_with_finite_numbers_or_a_project_error(api_model, method, args):
    home = api_model.mechanism.home
    arity = {"energy": 2, "inverse_kinematics": 1, "forward_kinematics": 2}.get(method, 3)
    call = args[:arity]
    if method in ("forward_dynamics", "inverse_dynamics", "energy"):
        call[0] = home + np.clip(np.nan_to_num(np.asarray(call[0], dtype=float), nan=0.0), -0.3, 0.3) \
            if isinstance(call[0], np.ndarray) and call[0].shape == (6,) and call[0].dtype.kind == "f" else call[0]
    try:
        out = getattr(api_model, method)(*call)
    except SrspmError as exc:
        assert isinstance(exc, (ValueError, TypeError)) or "pose" in str(exc) or "converge" in str(exc) or \
            "limit" in str(exc) or "non-finite" in str(exc), exc
        assert "\n" not in str(exc)
        return
    assert np.all(np.isfinite(out))
