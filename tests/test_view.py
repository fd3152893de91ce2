"""``ssmm view``: the page's data (frames, ground, bodies) and the page itself in a real
headless Chromium (ssmm/view/headless.py): it plays, shows the machine at two times, and
logs no error."""
from __future__ import annotations

import base64
import io
import json
import os
import re

import numpy as np
import pytest

from derive.ground import height_and_slope
from derive.model import load_model
from ssmm.cli import main
from ssmm.data.logs import read_log
from ssmm.view import headless
from ssmm.view.scene import build_scene

YELLOW = np.array([0xee, 0xb0, 0x21])      # the machine's colour in page.html (lit: darker or lighter)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    straight, bump = d / "straight.csv", d / "bump.csv"
    assert main(["simulate", "--scenario", "straight", "--duration", "3", "--out", str(straight), "--no-progress"]) == 0
    assert main(["simulate", "--scenario", "bump", "--duration", "6", "--out", str(bump), "--no-progress"]) == 0
    return {"straight": straight, "bump": bump, "dir": d}


def _unpack(b64):
    return np.frombuffer(base64.b64decode(b64), dtype="<f4")


def _page_data(path):
    text = path.read_text(encoding="utf-8")
    m = re.search(r'<script id="ssmm-data" type="application/json">(.*?)</script>', text, re.S)
    return text, json.loads(m.group(1))


def test_frames_are_the_log_decimated(logs):
    log = read_log(logs["straight"], min_samples=2)
    scene = build_scene(log, load_model(), rate=25.0)
    F = scene.data["frames"]
    cols = _unpack(F["data"]).reshape(len(F["columns"]), F["n"])
    got = dict(zip(F["columns"], cols))
    stride = 4                                            # 100 Hz log at 25 frames per second
    np.testing.assert_allclose(got["t"][:-1], (log.t - log.t[0])[::stride][:F["n"] - 1], atol=1e-6)
    np.testing.assert_allclose(got["x"][:-1], log.q[::stride, 0][:F["n"] - 1], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(got["q_arm"][:-1], log.q[::stride, 11][:F["n"] - 1], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(got["fn_fl"][:-1], log.extra["fn_fl"][::stride][:F["n"] - 1], rtol=1e-6)
    assert got["t"][-1] == pytest.approx(log.t[-1] - log.t[0])       # the last sample is always kept
    wheels = [b for b in scene.data["bodies"] if b["wheel"]]
    assert [b["load"] for b in wheels] == ["fn_fl", "fn_fr", "fn_rl", "fn_rr"]
    assert [b["column"] for b in scene.data["bodies"][1:]] == ["q_fl", "q_fr", "q_rl", "q_rr", "q_arm"]


def test_ground_heights_are_derive_grounds(logs, capsys):
    out = logs["dir"] / "bump.html"
    assert main(["view", str(logs["bump"]), "--scenario", "bump", "--out", str(out)]) == 0
    assert "ground: scenario bump" in capsys.readouterr().out
    _, data = _page_data(out)
    G = data["ground"]
    h = _unpack(G["heights"]).reshape(G["ny"] + 1, G["nx"] + 1)
    X, Y = np.meshgrid(G["x0"] + G["cell"] * np.arange(G["nx"] + 1), G["y0"] + G["cell"] * np.arange(G["ny"] + 1))
    ref, _, _ = height_and_slope(tuple(G["params"]), X, Y)
    np.testing.assert_allclose(h, ref, atol=1e-6)
    assert h.max() == pytest.approx(0.25, abs=0.01)                  # the bump is on the grid


def test_the_page_is_self_contained(logs):
    out = logs["dir"] / "straight.html"
    assert main(["view", str(logs["straight"]), "--out", str(out)]) == 0
    text, data = _page_data(out)
    assert "OrbitControls" in text and "WebGLRenderer" in text        # three.js inlined
    assert not re.search(r'<script[^>]+src=|<link[^>]+href=|https?://(?!www\.w3\.org)', text.replace(
        "http://www.w3.org", "")), "the page must not fetch anything"
    assert data["model"] == "cat262c" and data["frames"]["n"] == 151     # 3 s at 50 frames per second


def test_a_measured_log_without_loads_or_imu(logs, tmp_path):
    """Measured logs: no fn_* columns (no load arrows), no IMU columns."""
    raw = np.genfromtxt(logs["straight"], delimiter=",", names=True)
    keep = [n for n in raw.dtype.names if not n.startswith(("fn_", "acc_"))]
    path = tmp_path / "measured.csv"
    np.savetxt(path, np.column_stack([raw[n] for n in keep]), delimiter=",", header=",".join(keep), comments="")
    out = tmp_path / "measured.html"
    assert main(["view", str(path), "--out", str(out)]) == 0
    _, data = _page_data(out)
    assert all(b["load"] is None for b in data["bodies"])
    assert "fn_fl" not in data["frames"]["columns"]


@pytest.mark.parametrize("args, message", [
    (["view", "{d}/nothere.csv", "--out", "{d}/x.html"], "no such log file"),
    (["view", "{bad}", "--out", "{d}/x.html"], "missing column 'qw'"),
    (["view", "{log}", "--out", "{d}/x.html", "--rate", "0"], "--rate: must be a positive number"),
    (["view", "{log}", "--out", "{d}/x.html", "--rate", "nan"], "--rate: must be a positive number"),
    (["view", "{log}", "--out", "{d}", "--scenario", "bump"], "--out: {d}: is a folder"),
    (["view", "{log}", "--out", "{d}/x.html", "--scenario", "nope"], "nope"),
])
def test_bad_input_is_one_line_and_nothing_written(logs, tmp_path, capsys, args, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(logs["straight"].read_text().replace("qw", "qq", 1))
    subst = {"d": str(tmp_path), "bad": str(bad), "log": str(logs["straight"])}
    argv = [a.format(**subst) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmm: error:") and err.count("\n") == 0 and message.format(**subst) in err
    assert not (tmp_path / "x.html").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.csv"]


# --- in a real browser ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def chromium():
    why = headless.available()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"headless browser test cannot run in CI: {why}")
        pytest.skip(why)
    with headless.browser() as b:
        yield b


def _png(page, selector="#view") -> np.ndarray:
    """The picture of the 3-D scene (the page beside it holds the panels)."""
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(page.locator(selector).screenshot())).convert("RGB")).astype(int)


def machine_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of pixels of the machine's yellow (any shade: hue near it, saturated)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 90) & (r > b + 60) & (g > b + 30) & (r >= g)


READY = "window.ssmmView && window.ssmmView.ready"


def test_the_page_plays_and_shows_the_machine_in_chromium(logs, chromium, capsys):
    out = logs["dir"] / "bump_browser.html"
    assert main(["view", str(logs["bump"]), "--scenario", "bump", "--out", str(out)]) == 0
    with headless.open_page(out, browser_=chromium, ready=READY) as (page, problems):
        assert page.evaluate("ssmmView.duration") == pytest.approx(6.0)
        shots = {}
        for t in (0.5, 5.0):                       # the camera follows the machine (the default)
            page.evaluate(f"ssmmView.setTime({t})")
            shots[t] = _png(page)
        for t, img in shots.items():
            share = machine_pixels(img).mean()
            assert share > 0.01, f"t = {t}: {share:.4f} of the pixels show the machine"
            assert img.std() > 10, f"t = {t}: a blank canvas"
        # 9 m further on the bump's slope, the ground under it moved and the wheels turned
        assert (np.abs(shots[0.5] - shots[5.0]).sum(axis=2) > 30).mean() > 0.02
        # with the camera standing still, the machine drives across the picture
        page.evaluate("document.getElementById('follow').checked = false; ssmmView.setTime(0.5)")
        still = {}
        for t in (0.5, 1.5):
            page.evaluate(f"ssmmView.setTime({t})")
            still[t] = machine_pixels(_png(page))
        assert still[0.5].mean() > 0.01 and still[1.5].mean() > 0.01
        cols = [np.nonzero(still[t])[1].mean() for t in (0.5, 1.5)]
        assert abs(cols[1] - cols[0]) > 20, cols
        # play: time runs at the selected speed and the clock follows
        page.evaluate("ssmmView.setTime(0); ssmmView.setSpeed(1); ssmmView.play()")
        n0, t0 = page.evaluate("[ssmmView.rendered, performance.now()]")
        page.wait_for_timeout(1500)
        n1, t1, now = page.evaluate("[ssmmView.rendered, performance.now(), ssmmView.time()]")
        fps = (n1 - n0) / ((t1 - t0) / 1000)
        scale = page.evaluate("ssmmView.scale()")
        # the clock runs in real time (times the speed), however many frames the machine draws
        assert 0.5 * (t1 - t0) / 1000 < now <= 6.0
        assert page.inner_text("#clock").startswith("t = ")
        page.evaluate("ssmmView.setTime(1)")
        before = page.evaluate("ssmmView.playing()")
        page.click("#play")                                                  # the button toggles
        assert page.evaluate("ssmmView.playing()") == (not before)
        assert problems == []
    with capsys.disabled():
        print(f"\n  headless chromium: {fps:.1f} frames per second while playing (software WebGL; "
              f"resolution scale {scale:.2f})")


def test_simulate_view_writes_the_page_beside_the_plots(tmp_path, capsys):
    log, figs = tmp_path / "run.csv", tmp_path / "figs"
    assert main(["simulate", "--scenario", "bump", "--duration", "1", "--out", str(log), "--plot", str(figs),
                 "--view", "--no-progress"]) == 0
    page = figs / "run_view.html"
    assert str(page) in capsys.readouterr().out
    _, data = _page_data(page)
    assert data["title"] == "bump" and data["frames"]["n"] == 51
    assert max(_unpack(data["ground"]["heights"])) == pytest.approx(0.25, abs=0.01)   # the scenario's bump


def test_a_ros2_bag_is_viewed_like_its_csv(logs, tmp_path):
    """The log reader imports a bag (ssmm/bag): the view of an exported bag has the CSV's frames."""
    bag = tmp_path / "run"
    assert main(["bag", "export", str(logs["straight"]), "--out", str(bag)]) == 0
    for src, out in ((logs["straight"], tmp_path / "csv.html"), (bag, tmp_path / "bag.html")):
        assert main(["view", str(src), "--out", str(out)]) == 0
    a, b = (_page_data(tmp_path / n)[1]["frames"] for n in ("csv.html", "bag.html"))
    cols = [c for c in a["columns"] if c in b["columns"]]
    assert {"t", "x", "qw", "q_fl", "q_arm"} <= set(cols)
    A = dict(zip(a["columns"], _unpack(a["data"]).reshape(len(a["columns"]), a["n"])))
    B = dict(zip(b["columns"], _unpack(b["data"]).reshape(len(b["columns"]), b["n"])))
    assert a["n"] == b["n"]
    for c in ("t", "x", "y", "qw", "qz", "q_fl", "q_arm"):
        np.testing.assert_allclose(B[c], A[c], rtol=1e-5, atol=1e-5)


def test_a_bucket_and_a_mesh_are_drawn(logs, tmp_path, capsys):
    """A model with the bucket enabled (no q_bucket column: drawn at 0, with a note) and an
    STL mesh on the arm: the mesh's triangles are in the page, scaled."""
    from derive.model import DEFAULT_MODEL

    from tests.test_geometry import ARM_GEOMETRY, ARM_INERTIA, _tetra_stl
    _tetra_stl(tmp_path / "tip.stl", size=0.5)
    text = ARM_GEOMETRY.sub("", DEFAULT_MODEL.read_text()).replace(
        ARM_INERTIA, ARM_INERTIA + 'geometry = { mesh = "tip.stl", scale = 2.0, origin = ["l6", 0, 0] }\n')
    model_path = tmp_path / "bucket.toml"
    model_path.write_text(text.replace("enabled = false", "enabled = true"))
    out = tmp_path / "v.html"
    assert main(["view", str(logs["straight"]), "--model", str(model_path), "--out", str(out)]) == 0
    assert "no column 'q_bucket' for joint bucket: drawn at 0" in capsys.readouterr().err
    _, data = _page_data(out)
    bodies = {b["name"]: b for b in data["bodies"]}
    assert bodies["bucket"]["column"] is None and bodies["bucket"]["shapes"][0]["kind"] == "box"
    (mesh,) = bodies["arm"]["shapes"]
    tri = _unpack(mesh["triangles"]).reshape(-1, 3, 3)
    assert tri.shape[0] == 4 and np.ptp(tri.reshape(-1, 3), axis=0) == pytest.approx([1, 1, 1])
