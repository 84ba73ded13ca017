"""The MuJoCo engine of the sim-to-sim check reproduces the Newton env's observations, actions and episodes; its one
host copy of an env kernel, the measurements, agrees with the kernel on the same state."""

import importlib.util
import json

import mujoco
import numpy as np
import pytest
import torch

from warp_quad.env.config import ActionConfig, RandomizationConfig
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.eval.record import validate_record
from warp_quad.sim2sim.engine import MujocoQuadruped
from warp_quad.sim2sim.evaluation import MODEL_TERMS
from warp_quad.sim2sim.initial_states import newton_initial_states
from warp_quad.sim2sim.measure import lowest_z


def _pair(task="walk4", num_envs=1, randomize=False, mode="offsets", choice="learned"):
    # with randomisation, only the per-episode terms the MuJoCo engine applies (MODEL_TERMS change the MjModel)
    randomization = RandomizationConfig(enabled=randomize, **{term: False for term in MODEL_TERMS})
    env = QuadrupedEnv(
        task=task,
        num_envs=num_envs,
        device="cpu",
        seed=4,
        action=ActionConfig(mode=mode, choice=choice),
        randomization=randomization,
    )
    return env, MujocoQuadruped(env.cfg, num_envs)


def test_geometry_read_from_mujoco_equals_the_envs():
    env, engine = _pair()
    for field in (
        "haa_origin",
        "hfe_origin",
        "kfe_origin",
        "foot_center",
        "foot_radius",
        "thigh_a",
        "thigh_b",
        "shank_a",
        "shank_b",
        "trunk_a",
        "trunk_b",
        "trunk_radius",
    ):
        np.testing.assert_allclose(
            getattr(engine.geometry, field), getattr(env.geometry, field), atol=1e-6, err_msg=field
        )
    np.testing.assert_allclose(engine.com_offset, env.com_offset, atol=1e-6)


def test_the_same_randomised_episodes_start_with_the_same_observations():
    env, engine = _pair(task="walk3", num_envs=3, randomize=True)
    initial = newton_initial_states(env)  # resets env
    assert np.ptp(initial.stiffness_scale) > 0 and np.abs(initial.root_position[:, :2]).max() > 0.01  # really drawn
    obs, state = engine.reset(initial)
    torch.testing.assert_close(obs, env.obs, atol=1e-5, rtol=0)
    torch.testing.assert_close(state, env.state, atol=1e-5, rtol=0)


def test_one_control_step_with_the_collision_rmp_matches_newton_in_the_air():
    # The robot spawns 2 cm above the ground: the first control step is contact-free, so the PD law, action scale
    # and the RMP layer are all that act, and both engines must agree.
    env, engine = _pair(task="walk2", mode="ours")
    env.reset()
    engine.reset(newton_initial_states(env))
    offsets = torch.tensor(np.random.default_rng(1).uniform(-0.5, 0.5, (1, 4, 3)), dtype=torch.float32)
    choice = torch.ones(1, 4, dtype=torch.int64)
    newton_obs, newton_state, *_ = env.step((choice, offsets))
    obs, state, terminated, truncated, info = engine.step((choice, offsets))
    assert float(np.abs(engine.last_action).max()) > 0.1 and not terminated.any()
    torch.testing.assert_close(obs, newton_obs, atol=2e-4, rtol=0)
    torch.testing.assert_close(state, newton_state, atol=2e-4, rtol=0)


def test_randomised_first_step_matches_newton_with_the_envs_own_joint_error_draws_and_random_rmp_choice():
    # the dynamic joint error and the random choice override are the env's seeded draws in both engines
    env, engine = _pair(task="walk3", num_envs=3, randomize=True, mode="ours", choice="random")
    engine.reset(newton_initial_states(env))
    offsets = torch.tensor(np.random.default_rng(2).uniform(-0.5, 0.5, (3, 4, 3)), dtype=torch.float32)
    choice = torch.zeros(3, 4, dtype=torch.int64)
    newton_obs, newton_state, *_, newton_info = env.step((choice, offsets))
    obs, state, terminated, truncated, info = engine.step((choice, offsets))
    assert env.cfg.randomization.joint_dynamic_error > 0 and info["rmp_choice"].float().mean() > 0
    assert torch.equal(info["rmp_choice"], newton_info["rmp_choice"])
    torch.testing.assert_close(obs, newton_obs, atol=3e-4, rtol=0)
    torch.testing.assert_close(state, newton_state, atol=3e-4, rtol=0)


def test_host_measurements_equal_the_measurement_kernel_on_the_same_state():
    env, engine = _pair(task="walk3", num_envs=3, randomize=True)
    env.reset()
    generator = torch.Generator().manual_seed(5)
    for _ in range(15):  # landed, legs moving: feet on the ground, other parts off it
        env.step(0.5 * torch.randn(3, 4, 3, generator=generator))
    L, index = env.layout, engine.index
    joint_q = env.state_0.joint_q.numpy().reshape(3, -1).astype(np.float64)
    for w, data in enumerate(engine.datas):
        root = joint_q[w, L.root_coord : L.root_coord + 7]
        data.qpos[index.root_qpos : index.root_qpos + 3] = root[:3]
        data.qpos[index.root_qpos + 3 : index.root_qpos + 7] = np.concatenate([root[6:], root[3:6]])  # wxyz
        data.qpos[index.joint_qpos.ravel()] = joint_q[w, L.joint_coord.ravel()]
        mujoco.mj_kinematics(engine.model, data)
        mujoco.mj_comPos(engine.model, data)
    measured = engine._measure()
    views = env.views
    np.testing.assert_allclose(measured["com"], views.com.numpy(), atol=2e-5)
    np.testing.assert_allclose(measured["trunk_lowest"], views.trunk_lowest.numpy(), atol=2e-5)
    height = env.task.contact_height
    for w, data in enumerate(engine.datas):
        z = lowest_z(engine.model, data, index.leg_geoms.ravel()).reshape(4, 3)
        clear = np.abs(z - height) > 1e-4  # away from the threshold, where float32 and float64 may disagree
        assert clear[:, 2].all()
        np.testing.assert_array_equal(measured["foot_contact"][w], views.foot_contact.numpy()[w])
        legs = clear.all(axis=1)
        np.testing.assert_array_equal(measured["leg_contact"][w][legs], views.leg_contact.numpy()[w][legs])
        thighs = clear[:, 0]
        np.testing.assert_array_equal(measured["thigh_contact"][w][thighs], views.thigh_contact.numpy()[w][thighs])
    assert views.foot_contact.numpy().sum() > 0


def test_a_standing_robot_settles_to_the_same_height_in_both_engines():
    env, engine = _pair()
    env.reset()
    engine.reset(newton_initial_states(env))
    zero = torch.zeros(1, 4, 3)
    for _ in range(25):  # 0.5 s: landing and settling on soft PD gains
        _obs, _state, _reward, _terminated, _truncated, newton_info = env.step(zero)
        _obs, _state, terminated, _truncated, info = engine.step(zero)
    assert not terminated.any()
    newton_height = float(env.state_0.joint_q.numpy()[2])
    assert engine.datas[0].qpos[2] == pytest.approx(newton_height, abs=2e-3)
    np.testing.assert_allclose(info["com_error"].numpy(), newton_info["com_error"].numpy(), atol=3e-3)
    np.testing.assert_array_equal(info["foot_contact"].numpy(), newton_info["foot_contact"].numpy())


def test_play_mujoco_engine_writes_both_engines_records_and_a_video(tmp_path, capsys):
    from warp_quad import play
    from warp_quad.render.gl_backend import renderer_unavailable_reason

    out = tmp_path / "sim2sim.json"
    argv = [
        "--policy",
        "zero",
        "--task",
        "walk4",
        "--engine",
        "mujoco",
        "--episodes",
        "2",
        "--episode-seconds",
        "0.2",
        "--out",
        str(out),
        "--no-progress",
    ]
    can_render = renderer_unavailable_reason() is None and importlib.util.find_spec("imageio") is not None
    if can_render:
        argv += ["--video", str(tmp_path / "mujoco.gif"), "--fps", "10", "--width", "64", "--height", "48"]
    assert play.main(argv) == 0
    document = json.loads(out.read_text())
    assert document["schema"] == "warp_quad.sim2sim/1"
    for engine in ("newton", "mujoco"):
        record = validate_record(document[engine], engine)
        assert (record["task"], record["episodes"], record["max_episode_length"]) == ("walk4", 2, 10)
        assert record["extra"]["engine"] == engine and record["success"]["count"] == 2  # standing still succeeds
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[-1].startswith(f"written {out}") and any(
        line.startswith("| mujoco | walk4 | zero") for line in printed
    )
    if can_render:
        assert printed[-1] == f"written {out}, {tmp_path / 'mujoco.gif'}"
