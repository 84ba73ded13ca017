"""The sampling MPC baseline on the CPU: spline and update maths, world cloning, the planner, evaluate and report."""

import dataclasses
import json

import numpy as np
import pytest
import torch
import warp as wp

from warp_quad import evaluate as evaluate_cli
from warp_quad.env.config import ActionConfig, EnvConfig, RandomizationConfig, TaskConfig
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.eval.record import validate_record
from warp_quad.eval.report import table1_markdown
from warp_quad.eval.rollout import scripted_policy
from warp_quad.kernels.env.gait import subtract_gait_cost
from warp_quad.kernels.env.observations import STATE_DIM, TRUNK_LAYOUT
from warp_quad.kernels.env.stance import subtract_height_cost
from warp_quad.mpc.cloning import WorldCloner
from warp_quad.mpc.config import PlannerConfig, apply_overrides, check_planning_budget, for_device
from warp_quad.mpc.config import check_task as check_planner_task
from warp_quad.mpc.controller import MPCController
from warp_quad.mpc.gait import MAX_STRIDE, SwingPrior, gait_reference, leg_phases
from warp_quad.mpc.planner import SamplingPlanner
from warp_quad.mpc.spline import spline_basis, spline_shift
from warp_quad.mpc.update import candidate_weights, combine_candidates
from warp_quad.utils.config import ConfigError

# tiny and greedy (sharp temperature): it pays within a short episode, which is all a CPU test can run
TINY = dict(samples=6, horizon=6, knots=3, replan_every=2, noise=0.3, temperature=0.1)


# ------------------------------------------------------------------------------------------------ maths


def test_spline_passes_through_its_knots_and_shift_moves_a_ramp_on():
    basis = spline_basis(9, 3)  # knots at steps 0, 4, 8
    assert basis.shape == (9, 3)
    assert torch.equal(basis[[0, 4, 8]], torch.eye(3, dtype=basis.dtype))
    assert torch.allclose(basis.sum(1), torch.ones(9, dtype=basis.dtype))
    ramp = torch.tensor([0.0, 4.0, 8.0], dtype=basis.dtype)  # value = step
    assert torch.allclose(basis @ ramp, torch.arange(9, dtype=basis.dtype))
    shifted = spline_shift(9, 3, 3) @ ramp
    assert torch.allclose(shifted, torch.tensor([3.0, 7.0, 8.0], dtype=basis.dtype))  # past the end: held
    assert torch.equal(spline_basis(5, 1), torch.ones(5, 1, dtype=basis.dtype))  # one knot: a constant


def test_mppi_weights_favour_high_returns_and_best_of_picks_the_argmax():
    returns = torch.tensor([[1.0, 3.0, 2.0, 0.0], [5.0, 5.0, 5.0, 5.0]])
    weights = candidate_weights(returns, "mppi", temperature=0.5)
    assert torch.allclose(weights.sum(1), torch.ones(2))
    assert weights[0].argmax() == 1 and (weights[0, 1] > weights[0, 2] > weights[0, 0] > weights[0, 3])
    assert torch.allclose(weights[1], torch.full((4,), 0.25))  # equal returns: equal weights, no division by zero
    sharp = candidate_weights(returns, "mppi", temperature=1e-3)
    assert sharp[0, 1] > 0.999
    best = candidate_weights(returns, "best", temperature=0.5)
    assert torch.equal(best[0], torch.tensor([0.0, 1.0, 0.0, 0.0]))
    ranked = candidate_weights(returns, "rank", temperature=0.5)  # the better half by rank: log(2.5) - log(1, 2)
    top = torch.log(torch.tensor([2.5, 1.25]))
    assert torch.allclose(ranked[0], torch.stack([top.new_zeros(()), top[0], top[1], top.new_zeros(())]) / top.sum())
    falls = torch.tensor([[1.0, 3.0, 2.0, -300.0]])  # a fall cost far below does not change the survivors' weights
    assert torch.allclose(candidate_weights(falls, "rank", 0.5), ranked[:1])
    assert candidate_weights(falls, "mppi", 0.5)[0, :3].max() < 2 * candidate_weights(falls, "mppi", 0.5)[0, :3].min()
    candidates = torch.arange(2 * 4 * 2 * 3, dtype=torch.float32).view(2, 4, 2, 3)
    assert torch.equal(combine_candidates(best, candidates)[0], candidates[0, 1])


def test_bad_planner_settings_are_clear_errors():
    for fields, words in [
        ({"samples": 0}, "mpc.samples"),
        ({"horizon": 0}, "mpc.horizon"),
        ({"horizon": 4, "replan_every": 5}, "exceeds mpc.horizon"),
        ({"horizon": 4, "knots": 5}, "mpc.knots=5"),
        ({"update": "cem"}, "mppi, best, rank"),
        ({"noise": -1.0}, "mpc.noise"),
        ({"noise_decay": 0.0}, "noise_decay"),
        ({"gait_weight": -0.1}, "mpc.gait_weight"),
        ({"gait_period": 0.0}, "mpc.gait_period"),
        ({"gait_height": -0.05}, "mpc.gait_height"),
        ({"height_weight": -1.0}, "mpc.height_weight"),
        ({"height_tolerance": 0.0}, "mpc.height_tolerance"),
        ({"effort_weight": -0.5}, "mpc.effort_weight"),
        ({"swing_lift": -0.2}, "mpc.swing_lift"),
        ({"swing_stride": -1.0}, "mpc.swing_stride"),
        ({"stride_feedback": -1.0}, "mpc.stride_feedback"),
        ({"swing_share": 1.0}, "mpc.swing_share"),
        ({"lean": -0.01}, "mpc.lean"),
        ({"swing_share": -0.1}, "mpc.swing_share"),
        ({"contact_weight": -1.0}, "mpc.contact_weight"),
        ({"fall_cost": -100.0}, "mpc.fall_cost"),
        ({"support_weight": -1.0}, "mpc.support_weight"),
        ({"support_tolerance": 0.0}, "mpc.support_tolerance"),
    ]:
        with pytest.raises(ConfigError, match=words):
            PlannerConfig(**fields)
    with pytest.raises(ConfigError, match="samples"):
        apply_overrides(for_device("cpu"), ["sample=8"])  # unknown key: the known ones are listed
    cfg = PlannerConfig(samples=64, max_planning_worlds=256)
    assert check_planning_budget(cfg, robots=4, device="cpu", free_bytes=2**40) == 256
    with pytest.raises(ConfigError, match="5 robots x 64 samples = 320 planning worlds"):
        check_planning_budget(cfg, robots=5, device="cpu", free_bytes=2**40)
    with pytest.raises(ConfigError, match="GiB free"):
        check_planning_budget(cfg, robots=4, device="cpu", free_bytes=2**20)


def test_every_planner_setting_has_a_row_in_the_docs_settings_table():
    from pathlib import Path

    table = (Path(__file__).resolve().parents[1] / "docs" / "MPC.md").read_text()
    fields = [field.name for field in dataclasses.fields(PlannerConfig)]
    assert [name for name in fields if f"| `{name}`" not in table] == []


def test_defaults_per_device_are_tiny_on_cpu_and_dial_mpc_scale_on_cuda():
    cpu, cuda = for_device("cpu"), for_device("cuda:0")
    assert cpu.samples * cpu.horizon <= 128
    assert cuda.samples >= 256 and cuda.horizon == 25
    assert cuda.env_steps_per_control_step() == cuda.samples * 25 * cuda.iterations / cuda.replan_every


def test_reference_gait_trots_on_four_legs_steps_in_turn_on_three_alternates_on_two_and_is_off_on_one():
    four, three, two = leg_phases((0, 0, 0, 0)), leg_phases((1, 0, 0, 0)), leg_phases((1, 1, 0, 0))
    assert four == ([0.0, 0.5, 0.5, 0.0], [1.0] * 4, 0.5)  # LF+RH, then RF+LH
    phases, active, duty = three
    assert active == [0.0, 1.0, 1.0, 1.0] and sorted(phases[1:]) == pytest.approx([0, 1 / 3, 2 / 3])
    assert duty == pytest.approx(2 / 3)  # one leg in swing at a time: two always on the ground
    assert two == ([0.0, 0.0, 0.0, 0.5], [0.0, 0.0, 1.0, 1.0], 0.5)
    assert leg_phases((1, 1, 0, 1)) is None
    assert leg_phases((0, 0, 0, 0), 0.3) == ([0.0, 0.5, 0.5, 0.0], [1.0] * 4, pytest.approx(0.7))
    phases, active, duty = leg_phases((1, 0, 0, 0), 0.2)  # a crawl on three legs
    assert duty == pytest.approx(0.8) and phases == three[0] and active == three[1]
    swinging = [sum(a * (((t + 0.5) / 60 + p) % 1.0 >= duty) for p, a in zip(phases, active)) for t in range(60)]
    assert max(swinging) == 1 and swinging.count(0) == 24  # one swing at a time, all three down 40 % of the cycle
    assert gait_reference(PlannerConfig(gait_weight=0.1, swing_share=0.2), (1, 0, 0, 0), 0.02).duty == pytest.approx(
        0.8
    )
    assert gait_reference(PlannerConfig(gait_weight=0.0), (0, 0, 0, 0), 0.02) is None  # the default: R alone
    assert gait_reference(PlannerConfig(gait_weight=0.1), (1, 1, 0, 1), 0.02) is None


def foot_heights(env) -> np.ndarray:
    """[N, 4] height of each foot sphere's lowest point, from the model on the host (the kernel's reference)."""
    body_q = env.state_0.body_q.numpy()
    shape_body, shape_tf = env.model.shape_body.numpy(), env.model.shape_transform.numpy()
    radius = env.model.shape_scale.numpy()[:, 0]
    heights = np.zeros((env.num_envs, 4))
    for n in range(env.num_envs):
        for leg in range(4):
            s = n * env.layout.shapes_per_world + env.layout.leg_shapes[leg, 2]
            body = wp.transform(*body_q[shape_body[s]])
            centre = wp.transform_point(body, wp.vec3(*shape_tf[s][:3]))
            heights[n, leg] = centre[2] - radius[s]
    return heights


def test_gait_cost_is_the_weighted_squared_miss_of_each_gait_foot_and_skips_ended_worlds():
    env = QuadrupedEnv(task="walk3", num_envs=4, device="cpu", seed=2, randomize=True)
    env.reset()
    for _ in range(7):  # feet off their standing heights, 7 steps into the episode
        env.step(0.8 * torch.randn(4, 4, 3, generator=torch.Generator().manual_seed(5)))
    cfg = PlannerConfig(gait_weight=0.3, gait_period=0.4, gait_height=0.1, gait_tolerance=0.05)
    gait = gait_reference(cfg, (1, 0, 0, 0), env.control_dt)
    phases, active, duty = leg_phases((1, 0, 0, 0))
    alive = wp.array([1, 1, 0, 1], dtype=int)
    done = wp.array([False, False, False, True], dtype=bool)
    total = wp.array([1.0, 2.0, 3.0, 4.0], dtype=float)
    wp.launch(
        subtract_gait_cost,
        dim=4,
        inputs=[env.robot_args, gait, env.state_0.body_q, env.buffers.episode, done, alive, total],
    )
    seconds = env.buffers.episode.episode_step.numpy() * env.control_dt
    heights = foot_heights(env)
    expected = []
    for n, before in enumerate([1.0, 2.0]):
        cost = 0.0
        for leg in range(4):
            phase = (seconds[n] / 0.4 + phases[leg]) % 1.0
            target = 0.0 if phase < duty else 0.1 * np.sin(np.pi * (phase - duty) / (1 - duty))
            cost += active[leg] * ((target - max(heights[n, leg], 0.0)) / 0.05) ** 2
        expected.append(before - 0.3 * cost)
    result = total.numpy()
    assert seconds[0] == pytest.approx(7 * env.control_dt)
    assert result[:2] == pytest.approx(expected, rel=1e-4) and result[0] < 1.0
    assert result[2:].tolist() == [3.0, 4.0]  # an ended episode (or a world reset this step) costs nothing


def test_planner_with_a_gait_scores_the_same_candidates_lower_by_the_gait_cost_alone():
    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=1, randomize=True)
    env.reset()
    plain = SamplingPlanner(env, PlannerConfig(**TINY), seed=0)
    with_gait = SamplingPlanner(env, PlannerConfig(**TINY, gait_weight=0.2), seed=0)
    candidates = 0.3 * torch.randn(2, TINY["samples"], TINY["knots"], 12, generator=torch.Generator().manual_seed(1))
    returns = plain.rollout_returns(candidates.clone()).clone()
    returns_gait = with_gait.rollout_returns(candidates.clone()).clone()
    assert torch.all(returns_gait < returns)  # the trot asks feet to lift that these random offsets keep down
    assert torch.equal(plain.rollout_returns(candidates.clone()), returns)  # R itself is unchanged


def test_height_cost_is_the_weighted_squared_height_error_and_skips_ended_worlds():
    env = QuadrupedEnv(task="walk4", num_envs=4, device="cpu", seed=3, randomize=True)
    env.reset()
    for _ in range(5):  # the trunk off its target height
        env.step(0.8 * torch.randn(4, 4, 3, generator=torch.Generator().manual_seed(2)))
    alive = wp.array([1, 1, 0, 1], dtype=int)
    done = wp.array([False, False, False, True], dtype=bool)
    total = wp.array([1.0, 2.0, 3.0, 4.0], dtype=float)
    wp.launch(subtract_height_cost, dim=4, inputs=[0.4, 0.02, env.buffers.out.com_error, done, alive, total])
    dz = env.buffers.out.com_error.numpy()[:, 2]
    assert np.all(np.abs(dz[:2]) > 1e-3)  # the case the test is about: a real height error
    result = total.numpy()
    assert result[:2] == pytest.approx([1.0 - 0.4 * (dz[0] / 0.02) ** 2, 2.0 - 0.4 * (dz[1] / 0.02) ** 2], rel=1e-5)
    assert result[2:].tolist() == [3.0, 4.0]


def test_planner_with_a_height_term_prefers_the_candidate_that_keeps_the_trunk_up():
    env = QuadrupedEnv(task="walk4", num_envs=1, device="cpu", seed=1, randomize=False)
    env.reset()
    for _ in range(50):  # past the drop from the spawn height: the trunk stands near its target height
        env.step(torch.zeros(1, 4, 3))
    cfg = dict(TINY, samples=2)
    plain = SamplingPlanner(env, PlannerConfig(**cfg), seed=0)
    with_height = SamplingPlanner(env, PlannerConfig(**cfg, height_weight=1.0, height_tolerance=0.02), seed=0)
    candidates = torch.zeros(1, 2, TINY["knots"], 12)
    # candidate 1 bends every knee further (KFE, the third joint of a leg; front knees bend negative): the trunk sinks
    candidates[0, 1, :, 2::3] = torch.tensor([-0.8, -0.8, 0.8, 0.8])
    returns = plain.rollout_returns(candidates.clone()).clone()
    returns_height = with_height.rollout_returns(candidates.clone()).clone()
    assert torch.all(returns_height < returns)
    drop = (returns - returns_height)[0]
    assert drop[1] > 5 * drop[0]  # the sinking candidate pays far more than standing still
    assert torch.equal(plain.rollout_returns(candidates.clone()), returns)  # R itself is unchanged


def test_a_heavier_contact_weight_charges_the_planner_for_a_penalised_leg_down_and_leaves_the_task_alone():
    env = QuadrupedEnv(task="walk3", num_envs=1, device="cpu", seed=1, randomize=False)
    env.reset()
    for _ in range(20):  # standing on all four feet: walk3's penalised LF is down
        env.step(torch.zeros(1, 4, 3))
    cfg = dict(TINY, samples=2)
    plain = SamplingPlanner(env, PlannerConfig(**cfg), seed=0)
    heavy = SamplingPlanner(env, PlannerConfig(**cfg, contact_weight=5.0), seed=0)
    assert heavy.planning.task.reward_weights["contact_penalty"] == 5 * env.task.reward_weights["contact_penalty"]
    assert env.task.reward_weights["contact_penalty"] == -1.0  # the evaluated env keeps the task's reward
    candidates = torch.zeros(1, 2, TINY["knots"], 12)
    drop = plain.rollout_returns(candidates.clone()).clone() - heavy.rollout_returns(candidates.clone())
    assert torch.all(drop >= 4.0)  # four extra penalties per step at least once: LF stays down all horizon long


def test_a_fall_cost_charges_a_falling_candidate_once_and_leaves_the_task_alone():
    env = QuadrupedEnv(task="walk4", num_envs=1, device="cpu", seed=1, randomize=False)
    env.reset()
    q = env.model.joint_q.numpy().copy()
    q[2] = 0.5 * env.task.min_base_height  # the trunk below the fall height: every candidate falls on its first step
    env.set_joint_state(q[None], np.zeros((1, env.layout.dofs_per_world)))
    cfg = dict(TINY, samples=2)
    plain = SamplingPlanner(env, PlannerConfig(**cfg), seed=0)
    charged = SamplingPlanner(env, PlannerConfig(**cfg, fall_cost=100.0), seed=0)
    assert charged.planning.task.reward_weights["fall"] == -100.0
    assert env.task.reward_weights["fall"] == 0.0  # the evaluated env keeps the task's reward
    candidates = torch.zeros(1, 2, TINY["knots"], 12)
    drop = plain.rollout_returns(candidates.clone()).clone() - charged.rollout_returns(candidates.clone())
    torch.testing.assert_close(drop, torch.full_like(drop, 100.0))  # once: a fallen candidate earns nothing more


def test_effort_term_charges_the_squared_offsets_and_a_heavy_one_keeps_the_standing_plan():
    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=1, randomize=True)
    env.reset()
    candidates = 0.3 * torch.randn(2, TINY["samples"], TINY["knots"], 12, generator=torch.Generator().manual_seed(4))
    planner = SamplingPlanner(env, PlannerConfig(**TINY), seed=0)
    planner.rollout_returns(candidates)
    rolled = planner.actions_torch.view(TINY["horizon"], 2, TINY["samples"], 12)  # the actions rolled out
    assert torch.allclose(planner.candidate_effort(candidates), rolled.square().mean(dim=3).sum(dim=0), atol=1e-6)

    for _ in range(40):  # standing, past the drop from the spawn height: candidates now differ in what they earn
        env.step(torch.zeros(2, 4, 3))
    nominals = {}
    for weight in (0.0, 1e3):  # best-of from a zero nominal: candidate 0 (all zeros) costs no effort at all
        planner = SamplingPlanner(env, PlannerConfig(**dict(TINY, update="best"), effort_weight=weight), seed=0)
        planner.plan()
        nominals[weight] = planner.nominal.clone()
    assert nominals[0.0].abs().amax() > 0.1  # without the term some noisy candidate wins
    assert torch.equal(nominals[1e3], torch.zeros_like(nominals[1e3]))


def test_swing_prior_flexes_hip_and_knee_of_swinging_legs_along_the_standing_pose_and_holds_penalised_legs_up():
    default_q = np.array([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]], dtype=np.float32)
    cfg = PlannerConfig(swing_lift=0.3, gait_period=0.4)
    assert SwingPrior.build(PlannerConfig(), (0, 0, 0, 0), default_q, 0.5, 0.02, 0.5, "cpu") is None  # the default
    assert SwingPrior.build(cfg, (1, 1, 0, 1), default_q, 0.5, 0.02, 0.5, "cpu") is None  # walk1: no gait
    prior = SwingPrior.build(cfg, (1, 0, 0, 0), default_q, 0.5, 0.02, 0.5, "cpu")  # walk3: RF, LH, RH step in turn
    steps = 20  # one 0.4 s cycle at 50 Hz
    offsets = prior.offsets(torch.tensor([0, 7]), steps).view(steps, 2, 4, 3).numpy()
    phases, active, duty = leg_phases((1, 0, 0, 0))
    for world, start in enumerate([0, 7]):
        for h in range(steps):
            for leg in range(4):
                phase = ((start + h) * 0.02 / 0.4 + phases[leg]) % 1.0
                lift = np.sin(np.pi * (phase - duty) / (1 - duty)) if phase >= duty else 0.0
                lift = lift if active[leg] else 1.0  # the penalised leg is held at the swing's peak
                expected = lift * 0.3 / 0.5 * np.sign(default_q[leg]) * np.array([0.0, 1.0, 2.0])
                np.testing.assert_allclose(offsets[h, world, leg], expected, atol=1e-5)
    np.testing.assert_allclose(offsets[:, :, 0], np.broadcast_to([0.0, 0.6, -1.2], (steps, 2, 3)), atol=1e-6)
    assert offsets[..., 2].max() > 1.0 and offsets[..., 2].min() < -1.0  # hind knees flex positive, front negative
    crawl = SwingPrior.build(dataclasses.replace(cfg, swing_share=0.2), (1, 0, 0, 0), default_q, 0.5, 0.02, 0.5, "cpu")
    lifted = crawl.offsets(torch.tensor([0]), steps).view(steps, 4, 3)[:, 1:, 1].abs() > 1e-6  # stepping legs' HFE
    assert lifted.sum(dim=1).max() == 1 and (lifted.sum(dim=1) == 0).sum() >= 6  # the stance between two swings
    assert all(3 <= n <= 4 for n in lifted.sum(dim=0).tolist())  # each leg swings 0.2 x 20 steps (sin 0 at its start)


def test_striding_prior_sweeps_stance_feet_back_and_swing_feet_forward_at_the_desired_velocity():
    default_q = np.array([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]], dtype=np.float32)
    period, dt, height, scale = 0.48, 0.02, 0.5, 0.5  # 24 steps a cycle, 12 in stance
    cfg = PlannerConfig(swing_stride=1.0, stride_feedback=2.0, gait_period=period)
    prior = SwingPrior.build(cfg, (0, 0, 0, 0), default_q, scale, dt, height, "cpu")  # walk4: a trot, no lift
    with pytest.raises(RuntimeError, match="desired_velocity"):
        prior.offsets(torch.tensor([0]), 1)
    state = torch.zeros(2, STATE_DIM)
    state[:, TRUNK_LAYOUT.offset("target_velocity")] = 0.3  # the target walks forward
    state[1, TRUNK_LAYOUT.offset("com_to_target") + 1] = 0.05  # robot 1 is also 5 cm right of its target
    velocity = prior.desired_velocity(state)
    torch.testing.assert_close(velocity, torch.tensor([[0.3, 0.0], [0.3, 0.1]]))
    steps = round(period / dt)  # one cycle
    offsets = prior.offsets(torch.tensor([0, 0]), steps).view(steps, 2, 4, 3)
    amplitude = 0.3 * 0.5 * period / 2  # m: half the distance the body moves over one stance
    hip_flexion = -amplitude / height / scale  # foot forward of the hip: HFE back (-)
    # LF starts its stance with the foot forward and ends it behind; the swing brings it forward again
    torch.testing.assert_close(offsets[0, 0, 0], torch.tensor([0.0, hip_flexion, 0.0]))
    stance_end = round(0.5 * period / dt)
    assert offsets[stance_end - 1, 0, 0, 1].item() == pytest.approx((1 - 2 * 11 / 12) * hip_flexion)  # linear
    assert offsets[:stance_end, 0, 0, 1].diff().min() > 0  # sweeping back monotonically through the stance
    assert offsets[stance_end:, 0, 0, 1].diff().max() < 0  # and forward through the swing
    # RF trots half a cycle later; robot 1 also strides to its left (+HAA moves the foot to +y)
    torch.testing.assert_close(offsets[stance_end, 0, 1], torch.tensor([0.0, hip_flexion, 0.0]))
    torch.testing.assert_close(offsets[0, 1, 0, 0], torch.tensor(0.1 * 0.5 * period / 2 / height / scale))
    assert torch.all(offsets[..., 2] == 0)  # knees: no lift asked for
    state[:, TRUNK_LAYOUT.offset("com_to_target")] = 1.0  # a metre behind: the stride is capped at MAX_STRIDE
    prior.desired_velocity(state)
    far = prior.offsets(torch.tensor([0, 0]), 1).view(2, 4, 3)
    torch.testing.assert_close(far[:, 0, 1], torch.full((2,), -MAX_STRIDE / height / scale))
    held = SwingPrior.build(cfg, (1, 0, 0, 0), default_q, scale, dt, height, "cpu")  # walk3: LF held, no stride
    held.desired_velocity(state)
    assert torch.all(held.offsets(torch.tensor([0, 3]), steps).view(steps, 2, 4, 3)[:, :, 0, :2] == 0)


def test_lean_places_every_supporting_foot_towards_the_penalised_legs_and_leaves_them_alone():
    default_q = np.array([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]], dtype=np.float32)
    scale, height = 0.5, 0.5
    cfg = PlannerConfig(lean=0.05)
    assert SwingPrior.build(cfg, (0, 0, 0, 0), default_q, scale, 0.02, height, "cpu").lean.abs().max() == 0  # walk4
    prior = SwingPrior.build(cfg, (1, 0, 0, 0), default_q, scale, 0.02, height, "cpu")  # walk3: LF lifted
    offsets = prior.offsets(torch.tensor([0, 13]), 30).view(30, 2, 4, 3)
    assert torch.equal(offsets, offsets[:1, :1].expand_as(offsets))  # constant: a posture, not a motion
    step = 0.05 / np.sqrt(2) / (height * scale)  # action units: forward (-HFE) and left (+HAA) by 0.035 m each
    np.testing.assert_allclose(offsets[0, 0, 1:].numpy(), np.tile([step, -step, 0.0], (3, 1)), atol=1e-6)
    np.testing.assert_allclose(offsets[0, 0, 0].numpy(), 0.0, atol=1e-7)  # the lifted leg is not placed
    two = SwingPrior.build(cfg, (1, 1, 0, 0), default_q, scale, 0.02, height, "cpu")  # front legs penalised
    forward = [0.0, -0.05 / (height * scale), 0.0]  # both hind feet 5 cm forward, none sideways
    np.testing.assert_allclose(two.lean.view(4, 3)[2:].numpy(), np.tile(forward, (2, 1)), atol=1e-6)


def test_striding_prior_needs_a_level_trunk():
    check_planner_task(PlannerConfig(swing_stride=1.0), "z")
    check_planner_task(PlannerConfig(), "x")
    with pytest.raises(ConfigError, match="mpc.swing_stride needs a task with a level trunk"):
        check_planner_task(PlannerConfig(swing_stride=1.0), "x")
    with pytest.raises(ConfigError, match="mpc.lean needs a task with a level trunk"):
        check_planner_task(PlannerConfig(lean=0.05), "x")


def test_planner_rolls_out_and_plays_the_swing_prior_under_its_offsets():
    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=1, randomize=True)
    env.reset()
    for _ in range(3):
        env.step(torch.zeros(2, 4, 3))
    planner = SamplingPlanner(env, PlannerConfig(**TINY, swing_lift=0.4), seed=0)
    prior = planner._swing.offsets(env.views.episode_step, TINY["horizon"])  # [H, E, 12]
    assert prior.abs().amax() > 0.5  # some leg swings within the horizon
    candidates = 0.3 * torch.randn(2, TINY["samples"], TINY["knots"], 12, generator=torch.Generator().manual_seed(3))
    planner.rollout_returns(candidates)
    spline = torch.einsum("hk,eskd->hesd", planner.basis, candidates)
    rolled = planner.actions_torch.view(TINY["horizon"], 2, TINY["samples"], 12)
    torch.testing.assert_close(rolled, spline + prior.unsqueeze(2))
    planner.nominal.copy_(candidates[:, 1])
    played = planner.action(0).view(2, 12)
    torch.testing.assert_close(played, spline[0, :, 1] + prior[0])


def test_planner_strides_at_the_velocity_its_robots_need_when_it_replans():
    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=1, randomize=True)
    env.reset()
    for _ in range(10):
        env.step(torch.zeros(2, 4, 3))
    cfg = PlannerConfig(**TINY, swing_lift=0.3, swing_stride=1.0, stride_feedback=2.0)
    planner = SamplingPlanner(env, cfg, seed=0)
    planner.plan()
    trunk = env.state[:, : TRUNK_LAYOUT.dim]
    target_velocity = trunk[:, TRUNK_LAYOUT.offset("target_velocity") :][:, :2]
    to_target = trunk[:, TRUNK_LAYOUT.offset("com_to_target") :][:, :2]
    assert target_velocity[:, 0].abs().amin() > 0.2  # the target walks along the robot's heading
    torch.testing.assert_close(planner._swing.velocity, target_velocity + 2.0 * to_target)
    lift_only = SamplingPlanner(env, dataclasses.replace(cfg, swing_stride=0.0), seed=0)
    planner.nominal.zero_()  # as the other planner's, which has not planned: what differs is the prior
    stride = planner.action(0) - lift_only.action(0)
    assert stride[:, :, 2].abs().amax() == 0 and stride[:, :, :2].abs().amax() > 0.01  # hips stride, knees don't


# ------------------------------------------------------------------------------------------------ cloning


@pytest.mark.parametrize("mode", ["offsets", "ours"])
def test_cloned_world_reproduces_the_source_steps_bit_for_bit(mode):
    # randomised model, gains and joint static errors; the per-step actuator noise is what the planner leaves out
    cfg = EnvConfig(
        task=TaskConfig(name="walk3"),
        num_envs=2,
        device="cpu",
        seed=3,
        action=ActionConfig(mode=mode),
        randomization=RandomizationConfig(joint_dynamic_error=0.0),
    )
    source = QuadrupedEnv(cfg)
    planning = QuadrupedEnv(dataclasses.replace(cfg, num_envs=6))
    source.reset()
    planning.reset()
    generator = torch.Generator().manual_seed(0)

    def actions(n_src):
        offsets = 0.5 * torch.randn(n_src, 4, 3, generator=generator)
        choice = torch.randint(0, 2, (n_src, 4), generator=generator)
        return (choice, offsets) if mode == "ours" else offsets

    def repeat(action):
        if mode == "ours":
            return tuple(a.repeat_interleave(3, 0) for a in action)
        return action.repeat_interleave(3, 0)

    for _ in range(5):
        source.step(actions(2))
    mass_src = source.model.body_mass.numpy().reshape(2, -1)
    assert not np.array_equal(np.repeat(mass_src, 3, 0), planning.model.body_mass.numpy().reshape(6, -1))
    cloner = WorldCloner(source, planning, copies=3)
    cloner.clone_model()
    cloner.clone_state()
    assert np.array_equal(np.repeat(mass_src, 3, 0), planning.model.body_mass.numpy().reshape(6, -1))
    for _ in range(6):
        action = actions(2)
        _, _, reward_src, term_src, *_ = source.step(action)
        _, _, reward_plan, term_plan, _, info = planning.step(repeat(action))
        for name in ("joint_q", "joint_qd", "body_q"):
            src = getattr(source.state_0, name).numpy().reshape(2, -1)
            dst = getattr(planning.state_0, name).numpy().reshape(6, -1)
            assert np.array_equal(np.repeat(src, 3, 0), dst), name
        assert torch.equal(reward_src.repeat_interleave(3, 0), reward_plan)
        assert torch.equal(term_src.repeat_interleave(3, 0), term_plan)
    assert reward_src.abs().sum() > 0


# ------------------------------------------------------------------------------------------------ planner


@pytest.mark.parametrize("update", ["mppi", "best", "rank"])
def test_planner_improves_the_objective_over_its_nominal_sequence(update):
    env = QuadrupedEnv(task="walk4", num_envs=2, device="cpu", seed=1, randomize=True)
    env.reset()
    for _ in range(3):  # a fixed state a little into the episode
        env.step(torch.zeros(2, 4, 3))
    # a sharp MPPI temperature (TINY's): a weighted mean of mostly worse candidates need not beat the nominal
    cfg = PlannerConfig(**{**TINY, "noise": 0.5}, update=update)
    planner = SamplingPlanner(env, cfg, seed=0)

    def nominal_return():
        return planner.rollout_returns(planner.nominal.unsqueeze(1).expand(-1, cfg.samples, -1, -1).clone())[
            :, 0
        ].clone()

    before = nominal_return()
    assert torch.count_nonzero(planner.nominal) == 0
    planner.plan()
    candidate_returns = planner.returns_torch.view(2, cfg.samples).clone()
    after = nominal_return()
    assert torch.equal(candidate_returns[:, 0], before)  # candidate 0 is the nominal, and rollouts repeat exactly
    if update == "best":  # never worse than the nominal, better where any candidate was
        assert torch.equal(after, candidate_returns.max(dim=1).values)
        assert torch.all(after >= before) and torch.any(after > before), (before, after)
    elif update == "rank":  # a mean of the better half, by rank: it need not beat the nominal at this noise
        expected = combine_candidates(candidate_weights(candidate_returns, "rank", 0.0), planner.candidates)
        assert torch.allclose(planner.nominal, expected) and torch.count_nonzero(planner.nominal) > 0
    else:
        assert torch.all(after > before), (before, after)
    assert planner.env_steps == 3 * env.num_envs * cfg.samples * cfg.horizon  # three rollouts of P worlds x H


def test_mpc_follows_the_com_target_better_than_zero_actions_and_joins_table1(tmp_path, capsys):
    common = dict(episodes=2, device="cpu", seed=0, randomize=True, episode_seconds=0.5)
    zero = evaluate_cli.evaluate(scripted_policy("zero", "walk4", "cpu"), **common)
    out = tmp_path / "mpc.json"
    rc = evaluate_cli.main(
        [
            "--policy",
            "mpc",
            "--task",
            "walk4",
            "--episodes",
            "2",
            "--episode-seconds",
            "0.5",
            "--device",
            "cpu",
            "--seed",
            "0",
            "--out",
            str(out),
            *[f"--mpc={k}={v}" for k, v in TINY.items()],
        ]
    )
    assert rc == 0
    mpc = validate_record(json.loads(out.read_text()), str(out))
    assert mpc["method"] == "mpc" and mpc["checkpoint"] is None and mpc["success"]["count"] == 2
    assert sum(mpc["com_abs_dev"]["mean"]) < 0.8 * sum(zero["com_abs_dev"]["mean"])
    extra = mpc["extra"]
    assert extra["planner"]["samples"] == TINY["samples"] and extra["planner"]["horizon"] == TINY["horizon"]
    cost = extra["planner_cost"]
    assert cost["planning_worlds"] == 2 * TINY["samples"]
    # 25 control steps with a replan every 2: 13 replans x 6 samples x 6 steps / 25
    assert cost["env_steps_per_control_step"] == pytest.approx(13 * 6 * 6 / 25)
    assert extra["wall_s_per_control_step"] == pytest.approx(extra["rollout_seconds"] / extra["control_steps"])
    table = table1_markdown([(out, mpc)])
    walk4_row = next(line for line in table.splitlines() if line.startswith("| walk4 |"))
    cells = [c.strip() for c in walk4_row.strip("|").split("|")]
    header = next(line for line in table.splitlines() if line.startswith("| task |"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    # marked: shortened episodes (*) and fewer than 300 (dagger), not the paper's protocol
    assert cells[columns.index("mpc")].endswith("(n=2) *\u2020") and cells[columns.index("ours")] == "—"


def test_evaluate_cli_refuses_bad_mpc_settings_with_exit_2(tmp_path, capsys):
    out = tmp_path / "never.json"
    for argv, words in [
        (["--mpc", "samples=0"], "mpc.samples"),
        (["--mpc", "horizon=4", "--mpc", "replan_every=6"], "exceeds mpc.horizon"),
        (["--mpc", "max_planning_worlds=8", "--batch-size", "2"], "16 planning worlds"),
        (["--mpc", "samples=10000000", "--mpc", "max_planning_worlds=100000000"], "GiB free"),
        (["--task", "walk2", "--mpc", "swing_stride=1"], "needs a task with a level trunk"),
    ]:
        rc = evaluate_cli.main(["--policy", "mpc", "--episodes", "2", "--device", "cpu", "--out", str(out), *argv])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and err.count("\n") == 1, err
    assert evaluate_cli.main(["--policy", "zero", "--mpc", "samples=8", "--device", "cpu", "--out", str(out)]) == 2
    assert "--mpc settings need --policy mpc" in capsys.readouterr().err
    assert not out.exists()


def test_rmp_variant_plans_on_top_of_the_target_rmp_in_both_envs():
    from warp_quad.mpc.controller import mpc_env_config

    cfg = PlannerConfig(**TINY, rmp=True)
    env_cfg = dataclasses.replace(mpc_env_config("walk4", 0, cfg), num_envs=1)
    assert env_cfg.action.mode == "ours"
    env = QuadrupedEnv(env_cfg)
    controller = MPCController(env, cfg, seed=0)
    planning = controller.planner.planning
    assert planning.cfg.action.mode == "ours" and planning.cfg.action.choice == "target"
    obs, state = env.reset()
    for _ in range(2):
        actions, _ = controller(obs, state)
        obs, state, _, _, _, info = env.step(actions)
    assert torch.count_nonzero(info["rmp_choice"]) == 0  # every leg ran the target RMP
    assert torch.count_nonzero(planning.views.applied_choice) == 0
    # the planning worlds' joint targets got the target RMP's correction under the planner's offsets
    assert wp.to_torch(planning.action_layer.joint_correction).abs().sum() > 0
