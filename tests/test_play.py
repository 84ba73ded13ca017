"""play: rollouts rendered by MuJoCo from our MJCF into MP4 / GIF files that decode to the expected frames."""

import numpy as np
import pytest

from warp_quad import play
from warp_quad.render.gl_backend import renderer_unavailable_reason

imageio = pytest.importorskip("imageio.v3")
pytestmark = pytest.mark.skipif(
    renderer_unavailable_reason() is not None, reason=f"no offscreen OpenGL: {renderer_unavailable_reason()}"
)


def _decode(path):
    if path.suffix == ".mp4":
        return np.stack(list(imageio.imiter(path, plugin="FFMPEG")))
    return imageio.imread(path, index=None)[..., :3]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_play_writes_a_video_with_the_right_frames_that_show_a_moving_robot(suffix, tmp_path, capsys):
    out = tmp_path / f"clip{suffix}"
    rc = play.main(
        [
            "--policy",
            "random",
            "--task",
            "walk3",
            "--seconds",
            "0.4",
            "--fps",
            "25",
            "--envs",
            "2",
            "--width",
            "192",
            "--height",
            "96",
            "--device",
            "cpu",
            "--no-progress",
            "--video",
            str(out),
        ]
    )
    assert rc == 0
    frames = _decode(out)
    assert frames.shape == (10, 96, 192, 3)  # 0.4 s at 25 fps; two 96x96 views side by side
    for half in (frames[:, :, :96], frames[:, :, 96:]):
        assert half.std(axis=(1, 2, 3)).min() > 10  # each view shows a scene, not a flat colour
    motion = np.abs(frames[-1].astype(float) - frames[0].astype(float)).mean()
    assert motion > 1.0  # the random policy moves the legs
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"written {out}"


def _colour_counts(image):
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return {
        "yellow": int(((r > 170) & (g > 130) & (b < 90) & (r - b > 120)).sum()),  # COM target (1, 0.85, 0), shaded
        "green": int(((g > 120) & (g > r + 60) & (g > b + 60)).sum()),  # foot markers without contact
        "red": int(((r > 150) & (r > g + 90) & (r > b + 90)).sum()),  # foot markers with contact
        "purple": int(((b > 110) & (r > 70) & (g < r - 30) & (g < b - 60)).sum()),
    }  # penalised legs


def test_a_rendered_frame_shows_the_markers_and_the_tinted_penalised_legs():
    from warp_quad.env.quadruped import QuadrupedEnv
    from warp_quad.playback.newton_capture import capture_newton
    from warp_quad.render.renderer import GaitRenderer, TrackingCamera
    from warp_quad.render.scene import build_scene

    env = QuadrupedEnv(task="walk2", num_envs=1, device="cpu", seed=0, randomize=False)
    scene = build_scene(env.cfg.asset, 320, 240)
    trajectory = capture_newton(env, lambda obs, state: (np.zeros((1, 4, 3), np.float32), None), 2, scene)
    counts = {}
    for name, penalised, contact in (
        ("plain", (), None),
        ("air", trajectory.penalised_legs, np.zeros(4, bool)),
        ("ground", trajectory.penalised_legs, np.ones(4, bool)),
    ):
        renderer = GaitRenderer(build_scene(env.cfg.asset, 320, 240), 320, 240, penalised_legs=penalised)
        try:
            image = renderer.frame(
                trajectory.qpos[2, 0],
                TrackingCamera(),
                jump=True,
                foot_contact=contact,
                com_target=None if name == "plain" else trajectory.com_target[2, 0],
            )
        finally:
            renderer.close()
        counts[name] = _colour_counts(image)
    plain, air, ground = counts["plain"], counts["air"], counts["ground"]
    assert air["yellow"] > plain["yellow"] + 40  # the target sphere above the trunk (walk2's target is raised)
    assert air["green"] > 50 and plain["green"] == 0 and ground["green"] == 0  # four green feet in the air
    assert ground["red"] > air["red"] + 50  # red feet on the ground
    assert air["purple"] > 200 and plain["purple"] == 0  # walk2 penalises LF and RF: tinted


def test_newton_joint_coordinates_map_onto_mujoco_qpos_by_name():
    import mujoco
    import warp as wp

    from warp_quad.env.quadruped import QuadrupedEnv
    from warp_quad.playback.newton_capture import qpos_from_joint_q
    from warp_quad.render.scene import build_scene

    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=3, randomize=True)  # random yaw and position
    env.reset()
    env.step(np.random.default_rng(0).uniform(-1, 1, (2, 4, 3)).astype(np.float32))
    scene = build_scene(env.cfg.asset, 64, 64)
    joint_q = env.state_0.joint_q.numpy().reshape(2, -1)
    body_q = wp.to_torch(env.state_0.body_q).view(2, env.layout.bodies_per_world, 7).numpy()
    names = [label.rsplit("/", 1)[-1] for label in env.model.body_label[: env.layout.bodies_per_world]]
    data = mujoco.MjData(scene.model)
    for k, qpos in enumerate(qpos_from_joint_q(joint_q, env, scene)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(scene.model, data)
        for b, name in enumerate(names):
            body = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, name)
            np.testing.assert_allclose(data.xpos[body], body_q[k, b, :3], atol=1e-5, err_msg=name)
            xyzw = body_q[k, b, 3:]
            same = np.abs(np.dot(data.xquat[body], [xyzw[3], *xyzw[:3]]))
            assert same == pytest.approx(1.0, abs=1e-5), name


def test_frames_sample_simulated_time_at_the_video_rate():
    from warp_quad.playback.trajectory import Trajectory

    steps = 10
    trajectory = Trajectory(
        qpos=np.zeros((steps + 1, 1, 19)),
        com_target=np.zeros((steps + 1, 1, 3)),
        foot_contact=np.zeros((steps + 1, 1, 4), bool),
        reset=np.zeros((steps + 1, 1), bool),
        control_dt=0.02,
        penalised_legs=(),
    )
    assert trajectory.frame_states(25.0).tolist() == [0, 2, 4, 6, 8]  # 0.2 s at 25 fps, 50 Hz control
    assert trajectory.frame_states(100.0).tolist() == [0, 0, 1, 2, 2, 2, 3, 4, 4, 4, 5, 6, 6, 6, 7, 8, 8, 8, 9, 10][:20]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--video", "clip.avi"], "unknown video extension '.avi'"),
        (["--video", "clip.mp4", "--width", "161"], "even width and height"),
    ],
)
def test_bad_video_arguments_exit_2_before_simulating(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert play.main(["--policy", "zero", "--device", "cpu", *argv]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
