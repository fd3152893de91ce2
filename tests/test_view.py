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


# --- the panels, the camera, the address, the phone, the frame rate ---------------------------
@pytest.fixture(scope="module")
def log40(tmp_path_factory):
    """40 s of the mixed scenario (turns, the arm moving): the page-size budget's log."""
    path = tmp_path_factory.mktemp("view40") / "mixed40.csv"
    assert main(["simulate", "--scenario", "mixed", "--duration", "40", "--out", str(path), "--no-progress"]) == 0
    out = path.with_suffix(".html")
    assert main(["view", str(path), "--out", str(out)]) == 0
    return path, out


PAGE_BUDGET = 1.5e6          # bytes: the page of a 40-s log


def _csv(path):
    raw = np.genfromtxt(path, delimiter=",", names=True)
    return {n: raw[n] for n in raw.dtype.names}


def test_the_panels_plot_the_logs_samples_and_the_page_fits_its_budget(log40):
    path, out = log40
    assert out.stat().st_size <= PAGE_BUDGET, f"{out.stat().st_size / 1e6:.2f} MB for a 40-s log"
    _, data = _page_data(out)
    P, csv = data["plots"], _csv(path)
    cols = dict(zip(P["columns"], _unpack(P["data"]).reshape(len(P["columns"]), P["n"])))
    assert P["n"] <= 2500 and P["stride"] == 2                       # 4001 samples -> every second one
    idx = np.r_[np.arange(0, len(csv["t"]), 2)]
    np.testing.assert_allclose(cols["t"], csv["t"][idx] - csv["t"][0], atol=1e-5)
    plotted = [s["column"] for p in P["panels"] for s in p["series"]]
    assert {"vx", "wz", "dq_fl", "q_arm", "tau_arm", "fn_rr", "acc_z"} <= set(plotted)
    for c in plotted:
        np.testing.assert_allclose(cols[c], csv[c][idx], rtol=1e-6, atol=1e-6 * max(1, np.abs(csv[c]).max()))
    assert [f["name"] for f in data["named_frames"]] == ["base"]


def test_named_frames_are_drawn_as_triads(logs, tmp_path):
    from derive.model import DEFAULT_MODEL
    model = tmp_path / "imu.toml"
    model.write_text(DEFAULT_MODEL.read_text() + '\n[[frame]]\nname = "imu_link"\nbody = "base"\n'
                     'origin = [0.5, 0.0, 0.6]\nrpy = [0.0, 0.0, 1.5707963267948966]\n')
    out = tmp_path / "v.html"
    assert main(["view", str(logs["straight"]), "--model", str(model), "--out", str(out)]) == 0
    _, data = _page_data(out)
    base, imu = data["named_frames"]
    assert imu["name"] == "imu_link" and imu["body"] == 0 and imu["origin"] == pytest.approx([0.5, 0, 0.6])
    R = np.array(imu["R"]).reshape(3, 3)                 # the frame's axes in the base: x along the base's y
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-12)


def test_a_bag_through_a_topic_map(logs, tmp_path, capsys):
    bag = tmp_path / "run"
    assert main(["bag", "export", str(logs["straight"]), "--out", str(bag)]) == 0
    topic_map = tmp_path / "map.toml"
    topic_map.write_text('[pose]\ntopic = "/ssmm/odom"\n\n[twist]\ntopic = "/ssmm/odom"\n\n'
                         '[joints]\ntopic = "/ssmm/joint_states"\n')          # no IMU
    out = tmp_path / "bag.html"
    assert main(["view", str(bag), "--map", str(topic_map), "--out", str(out)]) == 0
    _, data = _page_data(out)
    titles = [p["title"] for p in data["plots"]["panels"]]
    assert "IMU specific force" not in titles and "wheel speeds" in titles
    capsys.readouterr()
    assert main(["view", str(logs["straight"]), "--map", str(topic_map), "--out", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmm: error:") and "not a ROS 2 bag" in err and err.count("\n") == 0


def _rects(page, selectors):
    return page.evaluate("sel => sel.map(s => { const r = document.querySelector(s).getBoundingClientRect(); "
                         "return [r.left, r.top, r.right, r.bottom]; })", selectors)


def _overlap(a, b):
    return min(a[2], b[2]) - max(a[0], b[0]) > 0.5 and min(a[3], b[3]) - max(a[1], b[1]) > 0.5


def test_the_panels_and_the_scene_in_chromium(log40, chromium, capsys):
    """Plays (the panels' marker follows), pauses (nothing drawn, the address holds the time),
    a drag across a panel moves the scene, the plotted arrays are the log's, >= 20 frames per
    second at 1280x720 in software WebGL, no console error."""
    path, out = log40
    csv = _csv(path)
    with headless.open_page(out, width=1280, height=720, browser_=chromium, ready=READY) as (page, problems):
        # the uPlot data arrays, as the page holds them, against the log
        got = page.evaluate("ssmmView.charts.map(u => u.data.map(a => Array.from(a)))")
        panels = page.evaluate("ssmmView.panels")
        assert len(got) == len(panels) >= 5
        idx = np.arange(0, len(csv["t"]), 2)
        for arrays, p in zip(got, panels):
            np.testing.assert_allclose(arrays[0], csv["t"][idx] - csv["t"][0], atol=1e-5)
            for s, a in zip(p["series"], arrays[1:]):
                ref = csv[s["column"]][idx]
                np.testing.assert_allclose(a, ref, rtol=1e-6, atol=1e-6 * max(1, np.abs(ref).max()))
        # the layout: scene, panels, bar side by side, none over another
        stage, charts, bar = _rects(page, ["#stage", "#charts", "#bar"])
        assert not _overlap(stage, charts) and not _overlap(stage, bar) and not _overlap(charts, bar)
        # play: the frame rate, the time and the panels' marker
        page.evaluate("ssmmView.setTime(0); ssmmView.setSpeed(1); ssmmView.play()")
        page.wait_for_timeout(800)
        n0, c0 = page.evaluate("[ssmmView.rendered, performance.now()]")
        page.wait_for_timeout(4000)
        n1, c1, t1, marks = page.evaluate("[ssmmView.rendered, performance.now(), ssmmView.time(), ssmmView.marks()]")
        fps = (n1 - n0) / ((c1 - c0) / 1000)
        assert fps >= 20, f"{fps:.1f} frames per second at 1280x720 (load average {os.getloadavg()[0]:.1f})"
        assert 3.0 < t1 < 8.0
        want = page.evaluate("ssmmView.charts.map(u => Math.round(u.valToPos(ssmmView.time(), 'x')))")
        assert all(abs(m - w) <= 8 for m, w in zip(marks, want)), (marks, want)     # drawn at the last frame
        # pause: no frame drawn while paused and the camera still; the address holds the time
        page.click("#play")
        assert not page.evaluate("ssmmView.playing()")
        page.wait_for_timeout(400)
        n2 = page.evaluate("ssmmView.rendered")
        page.wait_for_timeout(1000)
        assert page.evaluate("ssmmView.rendered") == n2
        t2 = page.evaluate("ssmmView.time()")
        assert page.evaluate("location.hash") == f"#t={t2:.2f}"
        # scrub: a drag across the first panel from a quarter to three quarters of its width
        box = page.locator(".u-over").first.bounding_box()
        y = box["y"] + box["height"] / 2
        page.mouse.move(box["x"] + 0.25 * box["width"], y)
        page.mouse.down()
        page.mouse.move(box["x"] + 0.75 * box["width"], y, steps=5)
        page.mouse.up()
        want_t = page.evaluate(f"ssmmView.charts[0].posToVal({0.75 * box['width']}, 'x')")
        t3 = page.evaluate("ssmmView.time()")
        assert t3 == pytest.approx(want_t, abs=0.1) and 25 < t3 < 35
        x, yb, _ = page.evaluate("ssmmView.base()")
        assert x == pytest.approx(np.interp(t3, csv["t"] - csv["t"][0], csv["x"]), abs=0.05)
        assert yb == pytest.approx(np.interp(t3, csv["t"] - csv["t"][0], csv["y"]), abs=0.05)
        # the camera presets redraw once each; the orbit stays above the ground
        for v in ("top", "side", "front", "reset"):
            n = page.evaluate("ssmmView.rendered")
            page.click(f"[data-view={v}]")
            page.wait_for_timeout(150)
            assert page.evaluate("ssmmView.rendered") > n
        assert page.evaluate("ssmmView.controls.maxPolarAngle") < np.pi / 2
        assert problems == []
    with capsys.disabled():
        print(f"\n  headless chromium, 40-s log at 1280x720: {fps:.1f} frames per second while playing "
              f"(software WebGL); page {out.stat().st_size / 1e6:.2f} MB")


def test_a_time_link_and_a_phone(log40, chromium):
    """``#t=12.3`` opens the view at that time; on a phone's viewport the panels come below the
    scene and nothing overlaps or runs off the side."""
    _, out = log40
    with headless.open_page(out, width=390, height=844, browser_=chromium, ready=READY, fragment="t=12.3") as (page, problems):
        assert page.evaluate("ssmmView.time()") == pytest.approx(12.3)
        assert page.inner_text("#clock").startswith("t = 12.30")
        stage, bar, charts = _rects(page, ["#stage", "#bar", "#charts"])
        assert stage[3] <= bar[1] + 0.5 and bar[3] <= charts[1] + 0.5          # scene, bar, panels, downwards
        assert page.evaluate("document.documentElement.scrollWidth") <= 390
        rects = _rects(page, ["#info", "#loads"]) + page.evaluate(
            "[...document.querySelectorAll('.panel, #bar > *')].map(e => { const r = e.getBoundingClientRect(); "
            "return [r.left, r.top, r.right, r.bottom]; })")
        assert all(r[0] >= -0.5 and r[2] <= 390.5 for r in rects)
        panels = rects[2:2 + len(page.evaluate("ssmmView.panels"))]
        assert all(not _overlap(a, b) for k, a in enumerate(panels) for b in panels[k + 1:])
        assert not _overlap(*_rects(page, ["#info", "#loads"]))
        assert machine_pixels(_png(page)).mean() > 0.01
        page.evaluate("location.hash = '#t=20'")                                   # an edited address
        page.wait_for_function("Math.abs(ssmmView.time() - 20) < 1e-6")
        assert problems == []
