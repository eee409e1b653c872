"""FlightLog.animate: frame count, moving frames, body drawing, formats and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageChops

import plant
from microflight import MicroflightError
from plant._animation import _rotation_matrices, frame_times
from plant._flightlog import FlightLog


def _log(duration=2.0, K=101, wings=((0.01, 0.0, 0.0), (-0.01, 0.0, 0.0))):
    """A flight along n1 while yawing at 1 rad/s (no simulation: fast and exactly known)."""
    t = np.linspace(0, duration, K)
    yaw = t.copy()
    pos = np.column_stack([0.05 * t, 0 * t, 0.15 + 0 * t])
    ref = np.zeros((K, 22))
    ref[:, 0], ref[:, 2] = 0.05 * t + 0.002, 0.15
    q = np.column_stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)])
    z = np.zeros
    return FlightLog(
        t=t, position=pos, velocity=z((K, 3)), quaternion=q, angular_velocity=z((K, 3)),
        reference=ref, reference_yaw=yaw, command=z((K, 4)), force=z((K, 3)), torque=z((K, 3)),
        disturbance_torque=z((K, 3)), saturated=z(K, bool), saturation=z(K),
        measurement=z((K, 16)), controller_state=z((K, 0)), actuator_state=z((K, 0)),
        robot_name="R", controller_name="C", info={"wing_positions": wings})


def _frames(path):
    with Image.open(path) as im:
        out = []
        for i in range(im.n_frames):
            im.seek(i)
            out.append(im.convert("RGB"))
        return out


@pytest.mark.parametrize(("speed", "fps", "n"), [(1.0, 5, 10), (2.0, 5, 5), (0.5, 3, 12)])
def test_gif_frame_count_is_duration_fps_over_speed(tmp_path, speed, fps, n):
    path = _log().animate(tmp_path / "f.gif", speed=speed, fps=fps, dpi=30)
    frames = _frames(path)
    assert len(frames) == n
    # the robot moves and yaws: consecutive frames differ
    assert all(ImageChops.difference(a, b).getbbox() is not None
               for a, b in zip(frames, frames[1:], strict=False))


def test_frame_times_follow_the_flight_clock():
    t = np.linspace(0.0, 2.0, 11)
    assert np.allclose(frame_times(t, 2.0, 5), [0.0, 0.4, 0.8, 1.2, 1.6])
    assert frame_times(t[:2], 1.0, 1).size == 1  # 0.2 s at 1 fps: at least one frame


def test_body_axes_are_the_rotated_basis():
    # yaw by 90 deg about n3: b1 -> n2, b2 -> -n1, b3 -> n3 (independent of plant.quaternion)
    q = np.array([[np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], [1.0, 0, 0, 0]])
    R = _rotation_matrices(q)
    assert np.allclose(R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert np.allclose(R[1], np.eye(3))


def test_robots_report_their_wings():
    bee, rb = plant.bee_plus_plus(), plant.robobee()
    assert bee.wing_positions.shape == (4, 3) and rb.wing_positions.shape == (2, 3)
    # Bee++: one wing in each quadrant at the lever arms d1, d2 (Bena et al. 2022, eq. (10))
    assert np.allclose(np.abs(bee.wing_positions[:, :2]), [bee.d2, bee.d1])
    assert {tuple(np.sign(w[:2])) for w in bee.wing_positions} == {(-1, -1), (1, -1), (-1, 1),
                                                                   (1, 1)}


def test_mp4(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = _log(duration=1.0, K=51).animate(tmp_path / "f.mp4", fps=8, dpi=30)
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 8


def test_folder_is_created(tmp_path):
    path = _log(duration=0.4, K=5).animate(tmp_path / "a" / "b" / "f.gif", fps=5, dpi=20)
    assert path.is_file() and len(_frames(path)) == 2


@pytest.mark.parametrize(("name", "kw", "match"), [
    ("f.png", {}, "gif or .mp4"),
    ("f", {}, "gif or .mp4"),
    ("f.gif", {"fps": 0}, "fps"),
    ("f.gif", {"speed": -1.0}, "speed"),
    ("f.gif", {"speed": float("nan")}, "speed"),
])
def test_bad_arguments_raise(tmp_path, name, kw, match):
    with pytest.raises(MicroflightError, match=match):
        _log().animate(tmp_path / name, **kw)


def test_bad_folder_raises(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(MicroflightError, match="path"):
        _log().animate(tmp_path / "file" / "f.gif", fps=5)
    (tmp_path / "d.gif").mkdir()
    with pytest.raises(MicroflightError, match="directory"):
        _log().animate(tmp_path / "d.gif", fps=5)


@pytest.mark.integration
def test_cli_fly_animate(tmp_path, capsys, monkeypatch):
    from experiments.cli import main

    monkeypatch.chdir(tmp_path)  # the CLI creates a missing out/ only inside the working folder
    path = tmp_path / "out" / "flight.gif"
    assert main(["fly", "hover", "--duration", "0.6", "--ideal", "--animate", str(path)]) == 0
    assert f"animation: {path}" in capsys.readouterr().out
    frames = _frames(path)
    assert len(frames) >= 8  # 0.6 s at 15 frames/s, less one log sample

