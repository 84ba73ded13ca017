"""Failure tasks (a leg fails mid-episode): the schedule, the observation, lift, limp, resets, snapshots, bad input."""

import json

import numpy as np
import pytest
import torch

from warp_quad.env.config import EnvConfig, TaskConfig
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.kernels.conventions import LEGS
from warp_quad.kernels.env.observations import (
    FAILURE_OBS_LAYOUT,
    FAILURE_STATE_LAYOUT,
    OBS_DIM,
    OBS_LAYOUT,
    STATE_DIM,
)
from warp_quad.utils.config import ConfigError

N = 6
FAILURE_STEP = 5  # a window of [0.1, 0.1] s at the 50 Hz control step
FAILED = FAILURE_OBS_LAYOUT.slice("failed_legs")
PENALISED = OBS_LAYOUT.offset("penalised")


def failure_env(mode="limp", seed=0, num_envs=N, **task):
    task = {"name": f"fail1-{mode}", "failure_window": (0.1, 0.1), **task}
    return QuadrupedEnv(task=task, num_envs=num_envs, device="cpu", seed=seed, randomize=False)


def schedule(env):
    return env.views.failure_step.numpy().copy(), env.views.failure_legs.numpy().copy()


@pytest.fixture(scope="module")
def limp_env():
    return failure_env("limp")


def test_the_schedule_is_reproducible_per_seed_and_differs_between_worlds():
    cfg = EnvConfig(task="fail1-lift", num_envs=64, seed=7)
    first, second, other = QuadrupedEnv(cfg), QuadrupedEnv(cfg), QuadrupedEnv(cfg, seed=8)
    for env in (first, second, other):
        env.reset()
    steps, legs = schedule(first)
    np.testing.assert_array_equal(steps, schedule(second)[0])
    np.testing.assert_array_equal(legs, schedule(second)[1])
    assert not np.array_equal(steps, schedule(other)[0])
    window = np.array(first.task.failure_window) / first.control_dt
    assert window[0] <= steps.min() and steps.max() <= window[1]
    assert len(np.unique(steps)) > 20  # uniform in 3-15 s: 64 worlds rarely share a step
    np.testing.assert_array_equal(legs.sum(axis=1), 1.0)  # one leg each, every leg drawn
    assert set(np.flatnonzero(legs.sum(axis=0))) == {0, 1, 2, 3}


def test_a_fixed_leg_two_legs_and_a_base_task_with_penalised_legs():
    env = failure_env("lift", failure_legs=["RH"])
    env.reset()
    np.testing.assert_array_equal(schedule(env)[1], np.tile([0.0, 0.0, 0.0, 1.0], (N, 1)))
    env = failure_env("lift", failure_count=2, num_envs=32)
    env.reset()
    legs = schedule(env)[1]
    np.testing.assert_array_equal(legs.sum(axis=1), 2.0)
    env = QuadrupedEnv(task={"name": "walk3", "failure_mode": "limp"}, num_envs=32, device="cpu", seed=1)
    env.reset()
    legs = schedule(env)[1]
    assert legs[:, 0].sum() == 0 and np.all(legs.sum(axis=1) == 1)  # walk3's LF is already penalised
    assert env.obs_dim == OBS_DIM  # failure_observed stays off: a walk3 policy reads its own observation


def test_the_failed_legs_reach_observation_state_and_info_on_the_right_step(limp_env):
    env = limp_env
    obs, state = env.reset()
    assert env.obs_dim == FAILURE_OBS_LAYOUT.dim and env.state_dim == FAILURE_STATE_LAYOUT.dim
    assert obs.shape == (N, 4, OBS_DIM + 4) and state.shape == (N, STATE_DIM + 4)
    legs = torch.from_numpy(schedule(env)[1])
    zero = torch.zeros(N, 4, 3)
    for step in range(1, FAILURE_STEP + 3):
        seen = obs.clone()  # what the policy acts on in this step
        obs, state, _reward, _term, _trunc, info = env.step(zero)
        failed_in_step = float(step - 1 >= FAILURE_STEP)  # the physics of this step had the leg failed
        np.testing.assert_array_equal(info["failed_legs"], legs * failed_in_step, err_msg=f"step {step}")
        observed = float(step >= FAILURE_STEP)  # the next step's physics will have it
        for leg in range(4):
            np.testing.assert_array_equal(obs[:, leg, FAILED], legs * observed, err_msg=f"step {step}")
        np.testing.assert_array_equal(state[:, FAILURE_STATE_LAYOUT.slice("failed_legs")], legs * observed)
        np.testing.assert_array_equal(obs[..., PENALISED], 0.0)  # limp: not penalised
        if failed_in_step:
            assert torch.equal(seen[:, 0, FAILED], legs)  # the step the leg first fails, the policy knew


def test_limp_gives_no_actuator_torque_only_passive_damping():
    env = failure_env("limp", limp_damping=0.0, failure_legs=["LF"])
    env.reset()
    push = torch.full((N, 4, 3), 0.8)  # every actuator driven hard
    dofs = env.layout.joint_dof  # [4, 3] per world
    per_world = env.layout.dofs_per_world
    for step in range(FAILURE_STEP + 2):
        env.step(push)
        joint_f = env.control.joint_f.numpy().reshape(N, per_world)
        lf, others = joint_f[:, dofs[0]], joint_f[:, dofs[1:].ravel()]
        assert np.abs(others).max() > 1.0
        if step >= FAILURE_STEP:
            np.testing.assert_array_equal(lf, 0.0)
        else:
            assert np.abs(lf).max() > 1.0
    damped = failure_env("limp", limp_damping=2.5, failure_legs=["LF"])
    damped.reset()
    for _ in range(FAILURE_STEP + 2):
        damped.step(push)
    qd = damped.state_0.joint_qd.numpy().reshape(N, per_world)[:, dofs[0]]
    joint_f = damped.control.joint_f.numpy().reshape(N, per_world)[:, dofs[0]]
    # the torque of the last substep, from the velocity it started with (state_0 moved on since): the same sign
    assert np.all(np.sign(joint_f) == -np.sign(qd)) or np.allclose(qd, 0.0, atol=1e-3)
    assert np.abs(joint_f).max() < 2.5 * np.abs(qd).max() + 1.0


def test_lift_penalises_the_failed_leg_from_the_failure_on():
    env = failure_env("lift", failure_legs=["LH"])
    obs, _state = env.reset()
    penalised_contacts = 0.0
    for step in range(1, 4 * FAILURE_STEP):
        obs, _state, _reward, _term, _trunc, info = env.step(torch.zeros(N, 4, 3))
        contact = info["leg_contact"][:, LEGS.index("LH")]  # the robot settles onto its feet
        penalty = info["reward_terms"]["contact_penalty"]
        failed = step - 1 >= FAILURE_STEP
        np.testing.assert_allclose(penalty, -contact if failed else 0.0, err_msg=f"step {step}")
        penalised_contacts += float(contact.sum()) if failed else 0.0
        np.testing.assert_array_equal(obs[:, LEGS.index("LH"), PENALISED], float(step >= FAILURE_STEP))
        np.testing.assert_array_equal(obs[:, LEGS.index("RH"), PENALISED], 0.0)
    assert penalised_contacts > 0  # the standing robot's LH foot was down after the failure


def test_an_ended_episode_draws_a_new_failure_and_snapshots_carry_it():
    env = QuadrupedEnv(task="fail1-lift", num_envs=N, device="cpu", seed=2, randomize=False)
    env.reset()
    before = schedule(env)
    snapshot = env.get_state()
    env.buffers.episode.episode_step.fill_(env.max_episode_length - 1)  # every world times out on the next step
    env.step(torch.zeros(N, 4, 3))
    after = schedule(env)
    assert not np.array_equal(before[0], after[0])  # the next episode's draw
    restored = QuadrupedEnv(task="fail1-lift", num_envs=N, device="cpu", seed=2, randomize=False)
    restored.reset()
    restored.set_state(snapshot)
    np.testing.assert_array_equal(schedule(restored)[0], before[0])
    np.testing.assert_array_equal(schedule(restored)[1], before[1])
    older = {k: v for k, v in snapshot.items() if "failure" not in k and "failed" not in k}
    restored.set_state(older)  # a checkpoint from before failures: no failure in its worlds
    assert not schedule(restored)[1].any()


def test_tasks_without_failures_keep_their_observation_and_draws():
    plain = QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=0)
    plain.reset()
    assert plain.obs_dim == OBS_DIM and plain.state_dim == STATE_DIM
    assert not schedule(plain)[1].any()
    assert TaskConfig(name="walk4").failure_mode == "none"
    assert TaskConfig(name="fail1-limp").failure_observed is True


@pytest.mark.parametrize(
    "override, expected",
    [
        ("env.task.failure_window=[3.0,25.0]", ["task.failure_window", "episode"]),
        ("env.task.failure_window=[8.0,4.0]", ["task.failure_window", "low <= high"]),
        ("env.task.failure_legs=[LF,XX]", ["XX", "task.failure_legs"]),
        ("env.task.failure_count=5", ["task.failure_count", "[1, 4]"]),
        ("env.task.failure_count=4", ["task.failure_count=4", "no leg to stand on"]),
        ("env.task.failure_mode=explode", ["explode", "lift", "limp"]),
        ("env.task.limp_damping=-1", ["limp_damping"]),
    ],
)
def test_bad_failure_settings_exit_2_with_one_line(capsys, tmp_path, override, expected):
    from warp_quad.train import main

    try:
        code = main(["--task", "fail1-limp", "--device", "cpu", "--run-dir", str(tmp_path / "run"), override])
    except SystemExit as exit_info:
        code = exit_info.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    for text in expected:
        assert text in err
    assert not (tmp_path / "run").exists()


def test_two_legs_failing_on_walk2_leave_no_leg_to_stand_on():
    with pytest.raises(ConfigError, match="no leg to stand on"):
        TaskConfig(name="walk2", failure_mode="lift", failure_count=2)


def test_failure_metrics_on_hand_made_episodes():
    from warp_quad.eval.failures import failure_metrics

    horizon, dt = 10, 0.5  # a 2 s window is 4 steps, a 1 s hold 2 steps
    distance = np.full((horizon, 3), 0.2)
    distance[:3, 0], distance[5:, 0] = 0.01, 0.01  # world 0: knocked off at its failure (step 3), back at step 5
    com_error = np.zeros((horizon, 3, 3))
    com_error[..., 0] = distance
    terminated = np.zeros((horizon, 3), dtype=bool)
    truncated = np.zeros((horizon, 3), dtype=bool)
    truncated[9, [0, 2]] = True  # worlds 0 and 2 reach the time limit
    terminated[2, 1] = True  # world 1 falls before its failure
    contact = np.zeros((horizon, 3, 4), dtype=bool)
    contact[6, 0, 0] = True  # world 0's failed leg touches once after its failure
    contact[1, 0, 0] = True  # ... and once before (not counted)
    metrics = failure_metrics(
        com_error=com_error,
        terminated=terminated,
        truncated=truncated,
        leg_contact=contact,
        failure_step=np.array([3, 5, 4]),
        failure_legs=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]]),
        control_dt=dt,
        mode="lift",
        window=(1.0, 2.5),
    )
    everything, lf, rf = metrics["all"], metrics["per_leg"]["LF"], metrics["per_leg"]["RF"]
    assert everything["episodes"] == 3 and everything["reached_failure"] == 2
    assert everything["success_rate"] == pytest.approx(2 / 3) and everything["success_after_failure"] == 1.0
    assert everything["recovered_rate"] == 0.5 and everything["recovery_s_median"] is None  # [1.0 s, never]
    assert lf["com_dev_before_m"] == pytest.approx((0.01 + 0.2) / 2)  # world 0: 0.01 over steps 0-2; world 2: 0.2
    assert lf["failed_leg_contact_after"] == pytest.approx(1 / (7 + 6))  # alive steps after: 3-9 and 4-9
    assert rf["episodes"] == 1 and rf["reached_failure"] == 0 and rf["success_after_failure"] is None
    only_world_0 = failure_metrics(
        com_error=com_error[:, :1],
        terminated=terminated[:, :1],
        truncated=truncated[:, :1],
        leg_contact=contact[:, :1],
        failure_step=np.array([3]),
        failure_legs=np.array([[1, 0, 0, 0]]),
        control_dt=dt,
        mode="lift",
        window=(1.0, 2.5),
    )
    assert only_world_0["all"]["recovery_s_median"] == pytest.approx(1.0)  # back within 5 cm 2 steps after


def test_an_evaluation_under_failures_reports_them_in_its_record(tmp_path):
    import dataclasses
    import json

    from warp_quad.eval.engine import evaluate
    from warp_quad.eval.record import read_record
    from warp_quad.eval.rollout import scripted_policy
    from warp_quad.utils.config import apply_overrides

    policy = scripted_policy("zero", "fail1-lift", "cpu", seed=0)
    short = {"task": {"episode_seconds": 0.6, "failure_window": [0.2, 0.3]}}
    policy = dataclasses.replace(policy, env_config=apply_overrides(policy.env_config, short))
    record = evaluate(policy, episodes=4, device="cpu", seed=0, randomize=False)
    failure = record["failure"]
    assert failure["mode"] == "lift" and failure["all"]["episodes"] == 4
    assert sum(group["episodes"] for group in failure["per_leg"].values()) == 4
    assert failure["all"]["failed_leg_contact_after"] > 0.5  # the zero policy keeps the failed leg down
    path = tmp_path / "runs" / "eval.json"
    path.parent.mkdir()
    path.write_text(json.dumps(record))
    assert read_record(path)["failure"] == failure
    plain = evaluate(
        scripted_policy("zero", "walk4", "cpu", seed=0),
        episodes=2,
        device="cpu",
        seed=0,
        randomize=False,
        episode_seconds=0.2,
    )
    assert "failure" not in plain
    (tmp_path / "runs" / "plain.json").write_text(json.dumps(plain))
    from warp_quad import report

    report.main(["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "report")])
    failures = (tmp_path / "report" / "failures.md").read_text()
    assert "| fail1-lift | zero | lift | all | 4 |" in failures
    table1 = (tmp_path / "report" / "table1.md").read_text()
    assert "fail1-lift" not in table1 and "| walk4 |" in table1  # Table 1 keeps the paper's protocol


def test_a_walk3_policy_meets_the_failure_of_the_leg_it_was_trained_to_lift():
    from warp_quad.eval.failures import failure_changes
    from warp_quad.utils.config import apply_overrides

    walk3 = EnvConfig(task="walk3")
    changed = apply_overrides(walk3, {"task": failure_changes(walk3.task, "lift", ("LF",))}, source="test")
    assert changed.task.penalised_legs == () and changed.task.failure_legs == ("LF",)
    assert changed.task.failure_mode == "lift" and changed.task.failure_observed is False
    walk4 = EnvConfig(task="walk4")
    anyleg = apply_overrides(walk4, {"task": failure_changes(walk4.task, "limp")}, source="test")
    assert anyleg.task.failure_candidates == LEGS and anyleg.task.penalised_legs == ()


def test_a_failure_task_policy_exports_its_wider_observation(tmp_path):
    from warp_quad import export_policy
    from warp_quad.export.load import load_torchscript_policy
    from warp_quad.learn.config import for_device, update_from_dict
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = update_from_dict(
        for_device("cpu"),
        {"env": {"task": {"name": "fail1-limp"}, "num_envs": 2}, "run": {"run_dir": str(tmp_path), "progress": False}},
    )
    runner = Runner(make_env(cfg), cfg, run_dir=tmp_path)
    assert runner.view.obs_dim == FAILURE_OBS_LAYOUT.dim
    checkpoint = runner.save(tmp_path / "checkpoints" / "ours.pt")
    out = tmp_path / "fail1-limp.pt"
    assert export_policy.main(["--checkpoint", str(checkpoint), "--out", str(out)]) == 0
    module, metadata = load_torchscript_policy(out)
    assert metadata["input"]["shape"] == ["batch", 4, FAILURE_OBS_LAYOUT.dim]
    assert metadata["input"]["fields"][-1]["name"] == "failed_legs"
    choice, offsets = module(torch.zeros(3, 4, FAILURE_OBS_LAYOUT.dim))
    assert choice.shape == (3, 4) and offsets.shape == (3, 4, 3)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--failure-legs", "LF"], "--failure-legs needs --failure"),
        (["--failure", "lift", "--failure-legs", "XX"], "expected legs out of LF, RF, LH, RH"),
        (["--failure", "explode"], "invalid choice: 'explode'"),
        (["--task", "walk1", "--failure", "lift", "--failure-legs", "LH"], "no leg to stand on"),
        (["--failure", "limp", "--episode-seconds", "2"], "task.failure_window [3.0, 15.0] must end before"),
        (["--failure-at", "1"], "--failure-at needs --failure lift or --failure limp (a walk4 policy has no"),
        (["--failure", "lift", "--failure-at", "25"], "task.failure_window [25.0, 25.0] must end before"),
        (["--failure", "lift", "--failure-at", "nan"], "must be a time >= 0 s, got 'nan'"),
    ],
)
def test_bad_failure_flags_of_evaluate_exit_2_and_write_nothing(capsys, tmp_path, argv, expected):
    from warp_quad import evaluate as evaluate_cli

    out = tmp_path / "eval.json"
    try:
        code = evaluate_cli.main(["--policy", "zero", "--task", "walk4", "--episodes", "2", "--out", str(out), *argv])
    except SystemExit as exit_info:
        code = exit_info.code
    assert code == 2 and expected in capsys.readouterr().err
    assert not out.exists()


def test_evaluate_runs_a_walk4_policy_under_a_limp_failure(capsys, tmp_path, monkeypatch):
    from warp_quad import evaluate as evaluate_cli

    monkeypatch.chdir(tmp_path)
    argv = ["--policy", "zero", "--task", "walk4", "--episodes", "2", "--failure", "limp", "--failure-legs", "RH"]
    assert evaluate_cli.main([*argv, "--no-progress"]) == 0
    record = json.loads((tmp_path / "eval_walk4_zero_seed0_limp-RH.json").read_text())
    assert record["task"] == "walk4" and record["failure"]["mode"] == "limp"
    assert list(record["failure"]["per_leg"]) == ["RH"] and record["failure"]["all"]["episodes"] == 2


def test_failure_at_fixes_the_failure_time_of_every_episode(capsys, tmp_path, monkeypatch):
    from warp_quad import evaluate as evaluate_cli

    monkeypatch.chdir(tmp_path)
    argv = ["--policy", "zero", "--task", "walk4", "--episodes", "3", "--episode-seconds", "0.4", "--no-progress"]
    assert evaluate_cli.main([*argv, "--failure", "limp", "--failure-at", "0.1"]) == 0
    record = json.loads((tmp_path / "eval_walk4_zero_seed0_limp_at0.1s.json").read_text())
    assert record["failure"]["window_s"] == [0.1, 0.1] and record["failure"]["all"]["episodes"] == 3
    # a failure task's policy keeps its own mode and takes the time alone
    assert evaluate_cli.main(["--policy", "zero", "--task", "fail1-lift", *argv[4:], "--failure-at", "0.2"]) == 0
    record = json.loads((tmp_path / "eval_fail1-lift_zero_seed0_at0.2s.json").read_text())
    assert record["failure"]["mode"] == "lift" and record["failure"]["window_s"] == [0.2, 0.2]


def test_play_flags_put_any_policy_through_a_failure_at_a_chosen_time():
    import argparse

    from warp_quad.eval.rollout import scripted_policy
    from warp_quad.eval.session import failure_from_args, failure_suffix
    from warp_quad.play import build_parser

    args = build_parser().parse_args(
        ["--policy", "zero", "--failure", "limp", "--failure-legs", "RH", "--failure-at", "2"]
    )
    policy = failure_from_args(scripted_policy("zero", "walk4", "cpu", seed=0), args)
    task = policy.env_config.task
    assert task.failure_mode == "limp" and task.failure_legs == ("RH",) and task.failure_window == (2.0, 2.0)
    assert failure_suffix(args) == "_limp-RH_at2s"
    none = argparse.Namespace(failure=None, failure_legs=None, failure_at=None)
    plain = scripted_policy("zero", "walk3", "cpu", seed=0)
    assert failure_from_args(plain, none) is plain and failure_suffix(none) == ""


def test_play_tints_a_failed_leg_from_the_frame_it_fails_in():
    from warp_quad.render.gl_backend import renderer_unavailable_reason

    if renderer_unavailable_reason() is not None:
        pytest.skip(f"no offscreen OpenGL: {renderer_unavailable_reason()}")
    from warp_quad.playback.newton_capture import capture_newton
    from warp_quad.render.renderer import GaitRenderer, TrackingCamera
    from warp_quad.render.scene import build_scene

    env = failure_env("limp", num_envs=1, failure_legs=["LF"])
    scene = build_scene(env.cfg.asset, 240, 180)
    steps = FAILURE_STEP + 3
    trajectory = capture_newton(env, lambda obs, state: (torch.zeros(1, 4, 3), None), steps, scene)
    np.testing.assert_array_equal(trajectory.failed_legs[:, 0, 0], np.arange(steps + 1) > FAILURE_STEP)
    assert not trajectory.failed_legs[:, 0, 1:].any()
    renderer = GaitRenderer(scene, 240, 180)
    try:
        images = [
            renderer.frame(trajectory.qpos[t, 0], TrackingCamera(), failed_legs=trajectory.failed_legs[t, 0], jump=True)
            for t in (FAILURE_STEP, steps, FAILURE_STEP)  # before, after, and before again (the tint is undone)
        ]
    finally:
        renderer.close()
    cyan = [int(((im[..., 2] > 170) & (im[..., 1] > 100) & (im[..., 0] < 90)).sum()) for im in images]
    assert cyan[1] > 40 and cyan[0] == cyan[2] == 0  # the failed leg, cyan only once it has failed


def test_the_mujoco_engine_fails_the_same_legs_at_the_same_step_as_newton():
    from warp_quad.sim2sim.engine import MujocoQuadruped
    from warp_quad.sim2sim.initial_states import newton_initial_states

    newton = failure_env("limp", num_envs=3)
    initial = newton_initial_states(newton)  # the Newton env's draws, failure included
    engine = MujocoQuadruped(newton.cfg, episodes=3)
    obs, _state = engine.reset(initial)
    assert obs.shape == (3, 4, FAILURE_OBS_LAYOUT.dim)
    legs = torch.as_tensor(initial.failure_legs, dtype=torch.float32)
    for step in range(1, FAILURE_STEP + 3):
        obs, _state, _term, _trunc, info = engine.step(torch.zeros(3, 4, 3))
        np.testing.assert_array_equal(info["failed_legs"], legs * float(step - 1 >= FAILURE_STEP))
        np.testing.assert_array_equal(obs[:, 0, FAILED], legs * float(step >= FAILURE_STEP))
    own = MujocoQuadruped(newton.cfg, episodes=16)._draw_initial_states()  # its own draw: the same distribution
    assert np.all(own.failure_step == FAILURE_STEP) and np.all(own.failure_legs.sum(axis=1) == 1)
