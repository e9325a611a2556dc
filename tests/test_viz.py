"""Visualization: camera framing, the static page's contents, ``fpik view`` and a real browser."""

from __future__ import annotations

import base64
import math
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import umsgpack

import fpik_pin as fp
from fpik_pin import viz
from fpik_pin.cli import main
from fpik_pin.paper_arms import arm_urdf_string
from fpik_pin.viz import live
from tests.helpers import chain_urdf

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: Grid points of the test trajectory (more than the frame cap used in one test).
N_POINTS = 60


def _circle_result(nominal: fp.Robot, plant_robot: fp.Robot, n: int = N_POINTS) -> fp.TrackResult:
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    x0 = nominal.pose12(q0)
    s = np.linspace(0.0, 2.0 * np.pi, n)
    targets = np.repeat(x0[None, :], n, axis=0)
    targets[:, 9] += 1.5 * np.sin(s)
    targets[:, 10] += 1.5 * (1.0 - np.cos(s))
    return fp.track(nominal, fp.ModelPlant(plant_robot), targets, q0)


@pytest.fixture(scope="module")
def result(nominal, exact) -> fp.TrackResult:
    return _circle_result(nominal, exact)


@pytest.fixture(scope="module")
def result_file(result, tmp_path_factory) -> Path:
    return result.save(tmp_path_factory.mktemp("viz") / "circle.npz")


@pytest.fixture(scope="module")
def page(result, tmp_path_factory) -> Path:
    return viz.write_html(result, None, tmp_path_factory.mktemp("page") / "circle.html")


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


# ---------------------------------------------------------------------------- camera framing
def _in_view(points, target, eye, fov_deg=viz.CAMERA_FOV_DEG, aspect=4 / 3):
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points) - eye
    depth = rel @ forward
    tan_v = math.tan(math.radians(fov_deg) / 2)
    return (
        (depth > 0)
        & (np.abs(rel @ up) <= depth * tan_v)
        & (np.abs(rel @ right) <= depth * tan_v * aspect)
    )


@pytest.mark.parametrize("extent", [0.01, 1.0, 15.0, 200.0])
def test_camera_view_sees_the_whole_bounding_box(rng, extent):
    points = rng.uniform(-extent, extent, size=(300, 3)) + np.array([extent, 3.0, 0.5 * extent])
    target, eye = viz.camera_view(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    np.testing.assert_allclose(target, 0.5 * (lo + hi))
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    assert _in_view(corners, target, eye).all()
    assert _in_view(points, target, eye).all()
    # Not absurdly far: within 3 bounding-sphere radii of the centre (a 1 m default would fail).
    radius = max(0.5 * np.linalg.norm(hi - lo), 0.05)
    assert np.linalg.norm(eye - target) < 3 * radius


def test_camera_view_frames_the_paper_arm_run(result, nominal, exact):
    frames = viz.animation_frames(len(result.q))
    points = viz.scene_points(result, [exact, nominal], frames)
    assert np.ptp(points, axis=0).max() > 10.0  # the paper arm spans metres, not 1 m
    target, eye = viz.camera_view(points)
    assert _in_view(points, target, eye).all()


def test_camera_view_rejects_no_points_and_no_direction():
    with pytest.raises(fp.ParameterError, match="finite point"):
        viz.camera_view(np.full((2, 3), np.nan))
    with pytest.raises(fp.ParameterError, match="non-zero"):
        viz.camera_view(np.zeros((2, 3)), direction=(0.0, 0.0, 0.0))


def test_animation_frames_subsample_evenly():
    assert viz.animation_frames(5).tolist() == [0, 1, 2, 3, 4]
    frames = viz.animation_frames(1000, 200)
    assert len(frames) == 200 and frames[0] == 0 and frames[-1] == 999
    assert np.all(np.diff(frames) > 0)
    assert viz.animation_frames(0).size == 0
    with pytest.raises(fp.ParameterError, match="max_frames"):
        viz.animation_frames(5, 0)


# ---------------------------------------------------------------------------- which robots
def test_result_robots_draws_the_exact_arm_and_the_nominal_ghost(result):
    nominal, real = viz.result_robots(result)
    assert nominal.source == "paper:nominal"
    assert real is not None and real.source == "paper:exact"


def test_result_robots_without_model_mismatch_has_no_ghost(nominal):
    same = _circle_result(nominal, nominal, n=5)
    _, real = viz.result_robots(same)
    assert real is None


def test_robot_from_source_reads_urdf_files(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(arm_urdf_string("nominal"))
    robot = viz.robot_from_source(str(path), "tool")
    assert robot.nq == 8 and robot.frame == "tool"
    with pytest.raises(fp.URDFError):
        viz.robot_from_source(str(tmp_path / "missing.urdf"))


def test_result_for_another_robot_is_refused(result):
    panda = fp.Robot.from_example_robot_data("panda")
    with pytest.raises(fp.ResultFileError, match="7 joints"):
        viz.check_result_robot(result, panda)
    # Same joint count, other joint names.
    joints = [("revolute", [0.0, 0.0, 0.5], [0.0, 0.0, 1.0])] * 8
    other = fp.Robot.from_urdf_string(chain_urdf(joints, tool=[0.1, 0.0, 0.0]), frame="tool")
    with pytest.raises(fp.ResultFileError, match="joints"):
        viz.check_result_robot(result, other)


# ---------------------------------------------------------------------------- static page
def test_static_page_is_self_contained_and_animated(page, result):
    html = page.read_text(encoding="utf-8")
    assert not page.with_name(page.name + ".tmp").exists()
    assert "MeshCat.Viewer" in html
    assert not re.search(r"<script[^>]+src=", html), "the page must not load scripts"
    assert not re.search(r"""(src|href)=["']https?:""", html), "the page must not use the network"
    cmds = _commands(html)
    paths = {c.get("path") for c in cmds}
    for node in ("arm/link_1", "ghost/link_1", "target_path/line", "measured_path/line"):
        assert f"/meshcat/fpik/{node}" in paths
    animations = [c for c in cmds if c["type"] == "set_animation"]
    assert len(animations) == 1
    anim = animations[0]
    assert anim["options"]["play"] is True
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    arm = tracks["/meshcat/fpik/arm/link_1"]
    assert {t["name"] for t in arm} == {".position", ".quaternion"}
    assert len(arm[0]["keys"]) == len(result.q)  # N_POINTS < MAX_FRAMES: one frame per point
    assert "/meshcat/fpik/measured_frame" in tracks and "/meshcat/fpik/target_frame" in tracks


def test_static_page_camera_frames_the_scene(page, result, nominal, exact):
    cmds = _commands(page.read_text(encoding="utf-8"))
    camera = {
        c["property"]: c["value"]
        for c in cmds
        if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"
    }
    root = next(c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat/fpik")
    shift = np.array(root["matrix"]).reshape(4, 4).T[:3, 3]
    x, z, minus_y = camera["position"]
    eye = -shift + np.array([x, -minus_y, z])  # back to world coordinates
    points = viz.scene_points(result, [exact, nominal], viz.animation_frames(len(result.q)))
    assert _in_view(points, -shift, eye).all()
    assert camera["far"] > np.linalg.norm(eye + shift)


def test_max_frames_caps_the_animation(result, tmp_path):
    html = viz.write_html(result, None, tmp_path / "p.html", max_frames=10).read_text()
    anim = next(c for c in _commands(html) if c["type"] == "set_animation")
    lengths = {len(t["keys"]) for a in anim["animations"] for t in a["clip"]["tracks"]}
    assert lengths == {10}


def test_mesh_arm_shows_its_meshes(tmp_path):
    panda = fp.Robot.from_example_robot_data("panda")
    q0 = panda.middle_configuration()
    targets = np.repeat(panda.pose12(q0)[None, :], 3, axis=0)
    res = fp.track(panda, fp.ModelPlant(panda), targets, q0)
    html = viz.write_html(res, panda, tmp_path / "panda.html").read_text()
    paths = {c.get("path", "") for c in _commands(html)}
    assert any(p.startswith("/meshcat/fpik/arm/visuals/") for p in paths)


# ---------------------------------------------------------------------------- fpik view
def test_cli_view_missing_file(tmp_path, capsys):
    assert main(["view", str(tmp_path / "nope.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_view_truncated_file(result_file, tmp_path, capsys):
    cut = tmp_path / "cut.npz"
    cut.write_bytes(result_file.read_bytes()[: result_file.stat().st_size // 2])
    assert main(["view", str(cut), "--html", str(tmp_path / "x.html")]) == 2
    assert "truncated" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


def test_cli_view_wrong_robot(result_file, tmp_path, capsys):
    out = tmp_path / "x.html"
    assert main(["view", str(result_file), "--robot", "panda", "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not for the robot panda" in err
    assert not out.exists()


def test_cli_view_draws_a_urdf_arm_at_the_result_frame_or_says_how_to_give_it(
    tmp_path, capsys, monkeypatch
):
    chain = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]
    path = tmp_path / "arm.urdf"
    path.write_text(chain_urdf(chain, tool=[0.2, 0, 0]))
    arm = fp.Robot.from_urdf(path, frame="l2")  # not the chain tip ("tool")
    q0 = np.array([0.2, 0.3])
    res = fp.track(arm, fp.ModelPlant(arm), np.array([arm.pose12(q0)] * 2), q0)
    res.save(tmp_path / "run.npz")
    seen = {}
    monkeypatch.setattr(viz, "write_html", lambda result, robot, out, **kw: seen.update(
        robot=robot) or Path(out))  # fmt: skip
    assert main(["view", str(tmp_path / "run.npz"), "--urdf", str(path), "--html", "p.html"]) == 0
    assert seen["robot"].frame == "l2"  # the result's frame, not the URDF's tip
    path.unlink()
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(tmp_path / "p.html")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist; give the nominal model with --urdf FILE" in err[0]


def test_cli_view_html(result_file, tmp_path, capsys):
    out = tmp_path / "sub" / "view.html"
    assert main(["view", str(result_file), "--html", str(out), "--no-ghost"]) == 0
    assert out.is_file() and f"wrote {out}" in capsys.readouterr().out
    paths = {c.get("path") for c in _commands(out.read_text())}
    assert "/meshcat/fpik/arm/link_1" in paths
    assert not any(str(p).startswith("/meshcat/fpik/ghost") for p in paths)


def test_cli_view_names_an_exact_urdf_of_another_arm(result_file, tmp_path, capsys):
    """--exact of another arm said only 'Frame "tool" not found; frames: ...', not which file."""
    other = tmp_path / "other.urdf"
    other.write_text(chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1])]))  # no frame "tool"
    argv = ["view", str(result_file), "--html", str(tmp_path / "v.html"), "--exact", str(other)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--exact {other} has no frame" in err[0], err


def test_cli_view_refuses_no_wait_with_html(result_file, tmp_path, capsys):
    """--no-wait (live mode only) was accepted with --html and did nothing."""
    out = tmp_path / "view.html"
    assert main(["view", str(result_file), "--html", str(out), "--no-wait"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--no-wait" in err[0] and "--html" in err[0], err
    assert not out.exists()


def test_cli_view_live_prints_the_url(result_file, capsys, monkeypatch):
    started = []
    new = live.new_visualizer

    def recording():
        vis = new()
        started.append(vis)
        return vis

    monkeypatch.setattr(live, "new_visualizer", recording)
    try:
        assert main(["view", str(result_file), "--no-wait", "--quiet"]) == 0
    finally:
        for vis in started:
            viz.close(vis)
    out = capsys.readouterr().out
    assert re.search(r"meshcat viewer: http://127\.0\.0\.1:\d+/static/", out)


def test_cli_view_live_stops_its_server_on_sigterm(result_file):
    proc = subprocess.Popen(
        [sys.executable, "-m", "fpik_pin.cli", "view", str(result_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/static/", line)
        assert match, line + proc.stderr.read()
        port = int(match.group(1))
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass  # the viewer is being served
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
        except OSError:
            return  # the server is gone
        time.sleep(0.2)
    pytest.fail("the meshcat server outlived fpik view")


# ---------------------------------------------------------------------------- a real browser
def screenshot(page: Path, png: Path, profile: Path) -> np.ndarray:
    """Renders ``page`` in headless chromium and returns the RGB image (floats in [0, 1])."""
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        "--window-size=1024,768",
        "--virtual-time-budget=4000",
        page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)
    assert png.is_file(), f"chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr}"
    return matplotlib.image.imread(str(png))[..., :3]


def orange_pixels(image: np.ndarray) -> int:
    """Pixels of the arm's orange (0xff7f0e under meshcat's lights: g ~ r/2, little blue)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return int(np.count_nonzero((r > 0.55) & (g > 0.3 * r) & (g < 0.7 * r) & (b < 0.25 * r)))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")
def test_static_page_renders_in_chromium(page, tmp_path):
    image = screenshot(page, tmp_path / "shot.png", tmp_path / "profile")
    assert image.shape == (768, 1024, 3)
    assert image.std() > 0.05, "blank screenshot"
    assert len(np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
    assert orange_pixels(image) > 1000, "the arm's orange is missing: the scene did not render"


def test_view_accepts_paper_as_the_nominal_arm(tmp_path):
    import numpy as np

    import fpik_pin as fp
    from fpik_pin.cli import main

    nominal = fp.paper_arm("nominal")
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    targets = np.array([nominal.pose12(q0 + 1e-3 * k) for k in range(4)])
    schedule = fp.Schedule(first=2, first_points=1, rest=2)
    result = fp.track(nominal, fp.ModelPlant(fp.paper_arm("exact")), targets, q0, None, schedule)
    path = result.save(tmp_path / "r.npz")
    out = tmp_path / "r.html"
    assert main(["view", str(path), "--robot", "paper", "--html", str(out), "--quiet"]) == 0
    assert out.exists()


def test_live_view_streams_a_run_at_a_bounded_rate(tmp_path):
    """fp.track(view=LiveView(...)) in a fresh interpreter: frames reach the drawing process,
    at most max_fps a second (plus the last one), and the numbers equal a run without a view."""
    script = tmp_path / "live.py"
    script.write_text(LIVE_SCRIPT)
    import os

    root = str(Path(__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=300, cwd=root, env=env)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().endswith("ok"), p.stdout


def test_a_live_view_opens_after_a_page_was_written_in_the_same_process(result, tmp_path):
    """Writing a page uses meshcat's zmq context; the forked drawing process must not reuse
    it (it hung until the 60 s start-up timeout)."""
    import os

    script = tmp_path / "both.py"
    script.write_text(
        "import sys, fpik_pin as fp\nfrom fpik_pin import viz\n"
        "from fpik_pin.viz.stream import LiveView\n"
        "result = fp.TrackResult.load(sys.argv[1])\n"
        "viz.write_html(result, None, sys.argv[2])\n"
        "with LiveView(fp.paper_arm('nominal'), fp.paper_arm('exact')) as view:\n"
        "    print(view.url(), flush=True)\n"
    )
    saved = result.save(tmp_path / "r.npz")
    root = str(Path(__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, str(script), str(saved), str(tmp_path / "p.html")],
                       capture_output=True, text=True, timeout=120, cwd=root, env=env)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert re.search(r"http://127\.0\.0\.1:\d+", p.stdout), p.stdout


def test_a_live_view_left_open_stops_its_server_when_python_ends(tmp_path):
    """A script that dies without close(): the drawing process ends and takes its server."""
    import os

    script = tmp_path / "crash.py"
    script.write_text(
        "import fpik_pin as fp\nfrom fpik_pin.viz.stream import LiveView\n"
        "view = LiveView(fp.paper_arm('nominal'))\nprint(view.url(), flush=True)\n"
        "raise SystemExit('the loop crashed')\n"
    )
    root = str(Path(__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=300, cwd=root, env=env)  # fmt: skip
    match = re.search(r"http://127\.0\.0\.1:(\d+)/static/", p.stdout)
    assert match and "the loop crashed" in p.stderr, p.stdout + p.stderr
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", int(match.group(1))), timeout=1).close()
        except OSError:
            return  # the server is gone
        time.sleep(0.2)
    pytest.fail("the meshcat server outlived the script")


class _FakeNode:
    def __init__(self, log, path):
        self.log, self.path = log, path

    def set_transform(self, T):
        self.log.append(("set_transform", self.path, np.array(T)))

    def set_object(self, obj, material=None):
        self.log.append(("set_object", self.path, obj))

    def delete(self):
        self.log.append(("delete", self.path, None))

    def set_property(self, key, value):
        self.log.append(("set_property", f"{self.path}.{key}", value))


class _FakeVisualizer:
    """Records the meshcat commands a scene sends."""

    def __init__(self):
        self.log = []

    def __getitem__(self, path):
        return _FakeNode(self.log, path)


def _frame(q, target, k, measured=True):
    from fpik_pin.viz.handoff import Frame

    point = np.array([[float(k), 0.0, 0.0]])
    measured_point = point + np.array([0.0, 1.0, 0.0])
    return Frame(np.array(q, float), target, point, measured_point if measured else point[:0])


def test_live_scene_frames_the_arms_reach(nominal, exact, tmp_path):
    """The live camera keeps the whole reach in view: the 15 m paper arm filled meshcat's
    default view. The scene is centred where the camera orbits, at the camera's distance."""
    from fpik_pin.viz.camera import camera_view
    from fpik_pin.viz.stream import LiveScene

    small = tmp_path / "small.urdf"  # a 0.5 m arm, offset from the world's origin
    small.write_text(chain_urdf([("revolute", np.array([1.0, 2.0, 0.3]), np.array([0, 0, 1])),
                                 ("revolute", np.array([0.0, 0.0, 0.3]), np.array([0, 1, 0]))],
                                tool=np.array([0.2, 0.0, 0.0])))  # fmt: skip
    for arm in (exact, fp.Robot.from_urdf(small)):
        vis = _FakeVisualizer()
        LiveScene(vis, arm, None)
        sent = {path: value for _, path, value in vis.log}
        joints = arm.joint_positions(arm.neutral())
        reach = np.linalg.norm(np.diff(joints, axis=0), axis=1).sum()
        target = -sent["live"][:3, 3]
        np.testing.assert_allclose(target, joints[0], atol=1e-9)  # the reach's centre
        x, y, z = sent["/Cameras/default/rotated/<object>.position"]
        distance = np.linalg.norm([x, -z, y])  # the camera frame is y-up
        corners = joints[0] + reach * np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1)
                                                for c in (-1, 1)])  # fmt: skip
        _, eye = camera_view(corners)
        assert distance == pytest.approx(np.linalg.norm(eye - joints[0]))
        assert distance > np.sqrt(3) * reach  # outside the reach's bounding sphere


def test_live_scene_sends_what_changed_and_the_paths_at_a_bounded_rate(nominal, exact):
    """A frame moves only the nodes that moved; the paths' new points go as short segments
    at most path_fps times a second, the whole path after a few; the final draw sends all."""
    from fpik_pin.viz.stream import LiveScene

    vis, clock = _FakeVisualizer(), _Clock()
    scene = LiveScene(vis, nominal, exact, path_fps=4.0, clock=clock)
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    target = nominal.pose12(q0)
    vis.log.clear()
    scene.draw(_frame(q0, target, 0))
    moved = {path for cmd, path, _ in vis.log if cmd == "set_transform"}
    assert "live/target" in moved and len(moved) == len(vis.log) - 4  # + 2 paths x 2 objects
    vis.log.clear()
    clock.t = 1 / 16  # the same state again: nothing moves; the paths are not due
    scene.draw(_frame(q0, target, 1))
    assert vis.log == []
    q1 = q0.copy()
    q1[7] += 0.1  # the last joint only: the nodes before it and the target stay
    clock.t = 2 / 16
    scene.draw(_frame(q1, target, 2))
    again = {path for cmd, path, _ in vis.log if cmd == "set_transform"}
    assert again and not again & {"live/arm/link_0", "live/ghost/link_0", "live/target"}
    assert all(cmd == "set_transform" for cmd, _, _ in vis.log)
    segments = []
    for k in range(3, 400):  # 25 s at 16 fps: the paths 4 times a second
        clock.t = k / 16
        vis.log.clear()
        scene.draw(_frame(q1, target, k, measured=k % 3 > 0))
        segments += [(path, obj) for cmd, path, obj in vis.log if cmd == "set_object"]
    assert len(segments) == 2 * 2 * 99  # at k = 4, 8, ..., 396; line and dots of both paths
    assert {p.rsplit("/", 2)[0] for p, _ in segments} == {"live/target_path", "live/measured_path"}
    assert any("/whole/" in p for p, _ in segments)  # sent whole now and then
    vis.log.clear()
    clock.t += 1 / 64  # not due, but final: the pending points go
    scene.draw(None, final=True)
    lines = [obj for cmd, path, obj in vis.log if cmd == "set_object" and path.endswith("line")]
    assert [o.geometry.position[:, -1].tolist() for o in lines] == [[399, 0, 0], [398, 1, 0]]
    with pytest.raises(fp.ParameterError, match="path_fps"):
        LiveScene(vis, nominal, None, path_fps=0.0)


def test_the_drawing_process_draws_at_most_max_fps_and_half_the_time():
    from fpik_pin.viz.stream import next_frame

    assert next_frame(0.05, 10.0, 10.01) == pytest.approx(10.05)  # fast: the frame period
    assert next_frame(0.05, 10.0, 10.2) == pytest.approx(10.4)  # slow: as long again, idle


LIVE_SCRIPT = """
import time
import numpy as np
import pytest
import fpik_pin as fp
from fpik_pin.viz.stream import LiveView
from tests.helpers import Sensor

nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
targets = np.array([nominal.pose12(q0 + 0.002 * k) for k in range(40)])
plain = fp.track(nominal, Sensor(exact), targets, q0, fp.PseudoinverseSolver())
fps = 5.0
view = LiveView(nominal, exact, max_fps=fps)
assert view.url().startswith("http://127.0.0.1:")
assert view.frames == 0  # the scene is built, nothing to draw yet
t0 = time.perf_counter()
seen = fp.track(nominal, Sensor(exact), targets, q0, fp.PseudoinverseSolver(), view=view)
# The online loop, watched by the same view: 2 s at 100 Hz.
tracker, sensor = fp.Tracker(nominal, fp.PseudoinverseSolver(), view=view), Sensor(exact)
q = q0.copy()
tracker.reset(q, sensor.measure(q))
for k in range(200):
    q = tracker.step(targets[k % len(targets)])
    tracker.observe(sensor.measure(q))
    time.sleep(0.01)
elapsed = time.perf_counter() - t0
view.close()
assert 1 <= view.frames <= elapsed * fps + 2, (view.frames, elapsed)  # niced: may starve
assert view.all_drawn and view.lost_points == 0  # the last state and every point, at close
np.testing.assert_array_equal(seen.q, plain.q)
with pytest.raises(fp.ParameterError, match="max_fps"):
    LiveView(nominal, max_fps=0)
with pytest.raises(fp.ParameterError, match="point_rate"):
    LiveView(nominal, point_rate=float("inf"))
with pytest.raises(fp.ParameterError, match="real must be a fpik_pin Robot"):
    LiveView(nominal, "exact.urdf")
print("ok")
"""


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class _Recorder:
    def __init__(self):
        self.updates = []

    def update(self, q, target, measured):
        self.updates.append((np.array(q), np.array(target), np.array(measured)))


def test_a_view_keeps_the_compiled_lane(nominal, exact):
    """A watched run keeps its lane and its numbers: one update per grid point."""
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    targets = np.array([nominal.pose12(q0 + 0.002 * k) for k in range(30)])
    plain = fp.track(nominal, fp.ModelPlant(exact), targets, q0, fp.DampedLeastSquaresSolver())
    view = _Recorder()
    seen = fp.track(
        nominal, fp.ModelPlant(exact), targets, q0, fp.DampedLeastSquaresSolver(), view=view
    )
    np.testing.assert_array_equal(seen.q, plain.q)
    assert len(view.updates) == len(targets)
    np.testing.assert_array_equal([u[0] for u in view.updates], seen.q)
    np.testing.assert_array_equal([u[1] for u in view.updates], targets)
    np.testing.assert_array_equal([u[2] for u in view.updates], seen.measured)


def test_an_arm_with_a_missing_mesh_is_drawn_as_sticks_and_says_which(tmp_path, caplog):
    from tests.helpers import arm_with_meshes

    arm = fp.Robot.from_urdf(arm_with_meshes(tmp_path))  # one of its meshes is gone.stl
    q0 = np.array([0.2, 0.3])
    res = fp.track(arm, fp.ModelPlant(arm), np.array([arm.pose12(q0)] * 2), q0)
    with caplog.at_level("WARNING", logger="fpik_pin.viz.figures"):
        html = viz.write_html(res, arm, tmp_path / "p.html").read_text()
    assert "meshes not drawn" in caplog.text and "gone.stl" in caplog.text
    assert "/meshcat/fpik/arm/link_1" in {c.get("path") for c in _commands(html)}
