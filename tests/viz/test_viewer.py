"""Pictures of runs, looked at as a person would: the viewer page in headless Chromium, the animation decoded.

The browser test needs Chromium and its WebDriver (Debian: ``apt-get install chromium chromium-driver``;
``.ci/run`` installs them); where they cannot be installed it is skipped and says so.
"""

import io
import json
import os
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.scenarios.runs import load_run
from srspm_ctrl.viz.animation import video_encoder, write_animation
from srspm_ctrl.viz.frames import motion_frames
from srspm_ctrl.viz.viewer import write_viewer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
DRIVER = shutil.which("chromedriver")
_NO_BROWSER = "Chromium and chromedriver are not installed (apt-get install chromium chromium-driver; .ci/run does)"
# on a developer's machine without a browser the page tests skip, saying why; in CI (which installs one) a
# missing browser is a failure, so the page is never silently untested
needs_browser = pytest.mark.skipif((CHROMIUM is None or DRIVER is None) and not os.environ.get("CI"), reason=_NO_BROWSER)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One run of each mechanism, written by the CLI with --animate (viewer.html and the animation beside)."""
    out = {}
    for name in ("circle", "heave_rss6", "circle_pus6", "freefall"):
        folder = tmp_path_factory.mktemp(name)
        assert main(["run", name, "--out", str(folder), "--animate", "--no-plots", "--quiet"]) == 0
        out[name] = folder
    return out


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None or DRIVER is None:
        pytest.fail(_NO_BROWSER)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1200,900",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--allow-file-access-from-files"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


def _open(driver, path, hash_=""):
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(f"file://{path}{hash_}")
    WebDriverWait(driver, 60).until(lambda d: d.execute_script("return document.body.dataset.ready === '1'"))
    time.sleep(0.5)  # the WebGL scene draws on the next animation frames


def _scene_crop(driver):
    """The screenshot's centre of the 3-D scene (the mechanism), as an (h, w, 3) array."""
    from PIL import Image

    rect = driver.execute_script(
        "var c = document.querySelector('#srspm-viewer .gl-container canvas') || "
        "document.querySelector('#srspm-viewer canvas'); var r = c.getBoundingClientRect();"
        "return [r.left, r.top, r.width, r.height, window.devicePixelRatio];")
    left, top, width, height, ratio = rect
    image = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"), dtype=float)
    x0, y0 = int((left + 0.2 * width) * ratio), int((top + 0.15 * height) * ratio)
    x1, y1 = int((left + 0.8 * width) * ratio), int((top + 0.75 * height) * ratio)
    return image[y0:y1, x0:x1]


@needs_browser
@pytest.mark.parametrize("name,legs", [("circle", 6), ("heave_rss6", 6), ("circle_pus6", 6), ("freefall", 6)])
def test_the_viewer_renders_the_mechanism_and_the_slider_moves_it(runs, browser, name, legs, tmp_path):
    page = runs[name] / "viewer.html"
    _open(browser, page)
    assert browser.execute_script("return window.srspmErrors") == []
    assert browser.execute_script("return window.srspmViewer.legs") == legs
    traces = browser.execute_script("return window.srspmViewer.div.data.map(function (d) { return d.name; })")
    assert sum(1 for t in traces if t and t.startswith("leg ")) == legs
    first = _scene_crop(browser)
    dark = np.mean(np.all(first < 120, axis=2))  # the legs are drawn dark grey on a light scene
    assert first.std() > 5 and dark > 0.002, "the scene is blank"
    frames = browser.execute_script("return window.srspmViewer.frames")
    browser.execute_script("return window.srspmViewer.show(arguments[0])", frames - 1)
    time.sleep(0.5)
    last = _scene_crop(browser)
    assert np.mean(np.abs(last - first) > 30) > 1e-4, "moving the slider did not change the picture"
    assert browser.execute_script("return window.srspmErrors") == []
    # the address can open a frame directly (for sharing a moment of a run)
    _open(browser, page, f"#frame={frames - 1}")
    again = _scene_crop(browser)
    assert np.mean(np.abs(again - last) > 30) < np.mean(np.abs(last - first) > 30)
    (tmp_path / f"{name}.png").write_bytes(browser.get_screenshot_as_png())


@needs_browser
@pytest.mark.parametrize("name", ["circle", "heave_rss6", "circle_pus6"])
def test_the_pages_leg_traces_are_the_mechanism_at_the_runs_poses(runs, browser, name):
    """After ``show(k)`` the page's leg traces end at the base and platform vertices of the recorded pose,
    computed from the model's numbers by the independent twin's own geometry, and equal the Python frames."""
    from srspm_ctrl.testing.pinocchio_twins import gibbs_rotation, oracle_hexagon_legs

    result = load_run(runs[name])
    frames = motion_frames(result, max_frames=240)
    base, top = oracle_hexagon_legs(result.meta["model"].spec)
    _open(browser, runs[name] / "viewer.html")
    n = len(frames.t)
    for k in sorted({0, n // 3, n - 1}):
        browser.execute_async_script("var done = arguments[1]; window.srspmViewer.show(arguments[0]).then("
                                     "function () { done(true); });", k)
        traces = browser.execute_script(
            "return window.srspmViewer.div._fullData.filter(function (d) { return d.name && d.name.indexOf('leg ') === 0; })"
            ".map(function (d) { return [Array.from(d.x), Array.from(d.y), Array.from(d.z)]; })")  # arrays as drawn
        pose = result.series["x"][frames.sample_of_frame[k]]
        rotation = gibbs_rotation(pose[3:])
        assert len(traces) == frames.legs
        for leg, (xs, ys, zs) in enumerate(traces):
            points = np.column_stack([xs, ys, zs])
            expected = np.array([chain[k][leg] for chain in frames.chain])
            assert np.max(np.abs(points - expected)) <= 1e-9
            assert np.max(np.abs(points[0] - base[leg])) <= 1e-9
            assert np.max(np.abs(points[-1] - (pose[:3] + rotation @ top[leg]))) <= 1e-9


def _gif_frames(path):
    from PIL import Image, ImageSequence

    with Image.open(path) as image:
        return [np.asarray(frame.convert("RGB"), dtype=float) for frame in ImageSequence.Iterator(image)]


def _mp4_frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3).astype(float) for f in reader]


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_the_animation_decodes_with_the_expected_frames(tmp_path, fmt):
    if fmt == "mp4" and video_encoder() is None:
        pytest.skip("imageio-ffmpeg is not installed (pip install imageio-ffmpeg): MP4 needs its encoder")
    result = sc.run_scenario("heave_rss6", progress=False)
    path = write_animation(result, tmp_path, fmt=fmt, max_frames=40)
    assert path.name == f"animation.{fmt}"
    frames = _gif_frames(path) if fmt == "gif" else _mp4_frames(path)
    expected = len(motion_frames(result, max_frames=40).t)
    assert len(frames) == expected
    assert np.mean(np.abs(frames[0] - frames[-1]) > 30) > 1e-3  # the platform moved, the clock advanced


def test_frames_follow_the_run_at_real_time_and_cap_long_runs():
    result = sc.run_scenario("circle", progress=False)
    frames = motion_frames(result, fps=30.0)
    assert len(frames.t) == int(np.floor(1.57 * 30)) + 1 and frames.speed == 1.0
    capped = motion_frames(result, fps=30.0, max_frames=20)
    assert len(capped.t) == 20 and capped.speed > 1.0 and "real time" in capped.title
    # the drawn platform centre is the run's pose
    model = result.meta["plant"]
    centre = frames.chain[-1].mean(axis=1)
    poses = result.series["x"][frames.sample_of_frame]
    offset = np.asarray(model.inverse_kinematics(poses[0]))[:3] - poses[0][:3]
    assert np.allclose(offset, 0.0) and np.allclose(centre[:, 2], poses[:, 2], atol=1e-9)


def test_a_finished_run_animates_later_and_bad_folders_are_refused(tmp_path, capsys):
    assert main(["run", "circle_rss6", "--out", str(tmp_path / "run"), "--no-plots", "--quiet"]) == 0
    result = load_run(tmp_path / "run")
    assert result.meta["model"].spec.mechanism == "rss"
    assert main(["animate", str(tmp_path / "run"), "--format", "gif", "--speed", "2"]) == 0
    assert (tmp_path / "run" / "animation.gif").is_file() and (tmp_path / "run" / "viewer.html").is_file()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["scenario"] == "circle_rss6"  # the run's own files are untouched
    (tmp_path / "empty").mkdir()
    assert main(["animate", str(tmp_path / "empty")]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_every_mechanism_writes_a_viewer_with_its_legs(tmp_path):
    import re

    for name in ("circle", "circle_rss6", "circle_pus6"):
        result = sc.run_scenario(name, progress=False)
        (tmp_path / name).mkdir()
        html = write_viewer(result, tmp_path / name, max_frames=10).read_text(encoding="utf-8")
        assert html.count('"name":"leg ') >= 6 and "srspmViewer" in html
        assert not re.search(r"<script[^>]+src=", html), "the page loads a script from elsewhere: not offline"


@pytest.mark.slow
@needs_browser
def test_every_shipped_scenario_animates_and_opens_in_the_viewer(browser, tmp_path):
    from srspm_ctrl.spec.files import scenario_search_path

    names = sorted({p.stem for d in scenario_search_path() for p in d.glob("*.yaml")})
    for name in names:
        result = sc.run_scenario(name, progress=False)
        folder = tmp_path / name
        folder.mkdir()
        write_animation(result, folder, max_frames=12, fmt="gif")
        page = write_viewer(result, folder, max_frames=12)
        _open(browser, page)
        assert browser.execute_script("return window.srspmErrors") == [], name
        assert browser.execute_script("return window.srspmViewer.legs") >= 3, name


def test_the_chromium_binary_runs_headless():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium; .ci/run does)")
    out = subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--dump-dom", "about:blank"],
                         capture_output=True, text=True, timeout=60)
    assert "<html" in out.stdout


def test_figures_drawn_side_by_side_are_the_figures_drawn_one_by_one(tmp_path, monkeypatch):
    """The tracking figures saved by forked children (one core each) equal, pixel for pixel, the same figures
    saved in this process one after the other."""
    from PIL import Image

    from srspm_ctrl.viz import plotting

    result = sc.run_scenario("circle", progress=False)
    forks, real_fork = [], plotting.os.fork
    monkeypatch.setattr(plotting.os, "fork", lambda: (forks.append(1), real_fork())[1])
    parallel = result.plot(tmp_path / "parallel")
    assert len(forks) == 2 or threading.active_count() > 1  # two children drew (unless threads made it unsafe)
    monkeypatch.delattr(plotting.os, "fork")  # no fork: the same figures, one after the other
    serial = result.plot(tmp_path / "serial")
    assert [p.name for p in parallel] == [p.name for p in serial] == ["path.png", "error.png", "efforts.png"]
    for a, b in zip(parallel, serial):
        assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b))), a.name


@needs_browser
def test_the_workspace_page_draws_the_feasible_poses_and_the_machine(browser, tmp_path):
    """workspace.html in the browser: no script error, one point per feasible pose of the map (at the poses the
    map found feasible), the machine's legs drawn at home, and a scene that is not blank."""
    model = sc.load_model("srspm", {"limits": {"actuator": [1.0, 1.5]}})
    wmap = sc.workspace(model, resolution=12, box_min=[-0.6, -0.6, 0.6], box_max=[0.6, 0.6, 1.7],
                        out_dir=tmp_path / "ws")
    _open(browser, tmp_path / "ws" / "workspace.html")
    assert browser.execute_script("return window.srspmErrors") == []
    state = browser.execute_script("return window.srspmWorkspace")
    assert state["feasible"] == int(wmap.feasible.sum()) == state["points"] > 0
    cloud = browser.execute_script("var d = document.getElementById('workspace')._fullData[0];"
                                   "return [Array.from(d.x), Array.from(d.y), Array.from(d.z)];")
    drawn = np.column_stack(cloud)
    expected = wmap.grid.coordinates()[wmap.feasible][:, 0:3]
    assert np.allclose(np.sort(drawn, axis=0), np.sort(expected, axis=0), atol=1e-9)
    traces = browser.execute_script("return document.getElementById('workspace').data.length")
    assert traces == 1 + 6 + 2  # the cloud, six legs, the base and platform rings
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("RGB"), dtype=float)
    assert image.std() > 5, "the page is blank"
