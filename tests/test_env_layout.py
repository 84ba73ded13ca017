"""The declared observation / state layouts: every named slice holds its quantity (computed here independently
in numpy from the simulation state), the dimensions follow from the layouts, and the docs show the same tables."""

from pathlib import Path

import numpy as np
import pytest
import torch

from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.kernels.env.observations import OBS_DIM, OBS_LAYOUT, STATE_DIM, STATE_LAYOUT
from warp_quad.kernels.env.rewards import REWARD_TERMS

N = 3
DOCS = Path(__file__).resolve().parent.parent / "docs" / "ENVIRONMENT.md"


def rotate(q, v):
    xyz, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


def rotate_inv(q, v):
    return rotate(q * np.array([-1.0, -1.0, -1.0, 1.0]), v)


def transform_point(X, p):
    return X[..., :3] + rotate(X[..., 3:], p)


@pytest.fixture(scope="module")
def scored_env():
    env = QuadrupedEnv(task="walk3", num_envs=N, device="cpu", seed=4, randomize=True)
    env.reset()
    gen = torch.Generator().manual_seed(2)
    for _ in range(15):
        actions = 0.5 * torch.randn(N, 4, 3, generator=gen)
        env.step(actions)
    env.views.choice.copy_(torch.tensor([[0, 1, 1, 0], [1, 1, 1, 1], [0, 0, 1, 0]]))
    env.score_current_state()  # observes the current state with these choices
    return env, actions


def expected_fields(env, actions):
    """Every observation quantity per world and leg, from the simulation state, in numpy."""
    L, m = env.layout, env.model
    q = env.state_0.joint_q.numpy().reshape(N, -1)
    qd = env.state_0.joint_qd.numpy().reshape(N, -1)
    body_q = env.state_0.body_q.numpy().reshape(N, L.bodies_per_world, 7)
    body_qd = env.state_0.body_qd.numpy().reshape(N, L.bodies_per_world, 6)
    mass = m.body_mass.numpy().reshape(N, -1)
    com_local = m.body_com.numpy().reshape(N, -1, 3)
    com = (mass[..., None] * transform_point(body_q, com_local)).sum(1) / mass.sum(1, keepdims=True)
    X, twist = body_q[:, L.base_body], body_qd[:, L.base_body]
    rot = X[:, 3:]
    t = env.views.episode_step.numpy()[:, None] * env.control_dt
    heading = env.views.target_heading.numpy()
    target = env.views.target_origin.numpy() + heading * env.task.target_speed * t
    shapes = m.shape_transform.numpy()
    shape_body = m.shape_body.numpy()
    radius = m.shape_scale.numpy()[:, 0]
    feet = np.arange(N)[:, None] * L.shapes_per_world + L.leg_shapes[:, 2][None]  # [N, 4] foot spheres
    foot_z = transform_point(env.state_0.body_q.numpy()[shape_body[feet]], shapes[feet][..., :3])[..., 2] - radius[feet]
    trunk = {
        "projected_gravity": rotate_inv(rot, np.array([0.0, 0.0, -1.0])),
        "linear_velocity": rotate_inv(rot, twist[:, :3]),
        "angular_velocity": rotate_inv(rot, twist[:, 3:]),
        "com_to_target": rotate_inv(rot, target - com),
        "target_velocity": rotate_inv(rot, heading * env.task.target_speed),
        "trunk_height": X[:, 2:3],
        "posture_axis": rotate_inv(rot, np.array(env.task.posture_vector)),
    }
    per_leg = {
        "joint_pos": q[:, L.joint_coord] - env.default_q,  # [N, 4, 3]
        "joint_vel": qd[:, L.joint_dof],
        "last_action": actions.numpy(),
        "last_choice": np.array([[0, 1, 1, 0], [1, 1, 1, 1], [0, 0, 1, 0]], dtype=np.float32)[..., None],
        "foot_contact": (foot_z < env.task.contact_height).astype(np.float32)[..., None],
        "penalised": np.broadcast_to(env.task.penalised_mask[None, :, None], (N, 4, 1)),
        "leg_id": np.broadcast_to(np.eye(4), (N, 4, 4)),
        "phase": np.broadcast_to(env.views.episode_step.numpy()[:, None, None] / env.max_episode_length, (N, 4, 1)),
    }
    return trunk, per_leg


def test_every_observation_slice_holds_its_quantity(scored_env):
    env, actions = scored_env
    trunk, per_leg = expected_fields(env, actions)
    assert set(OBS_LAYOUT.names) == set(trunk) | set(per_leg)  # a new field needs its check here
    obs = env.obs.numpy()
    for name in OBS_LAYOUT.names:
        got = obs[:, :, OBS_LAYOUT.slice(name)]
        want = np.broadcast_to(trunk[name][:, None], got.shape) if name in trunk else per_leg[name]
        np.testing.assert_allclose(got, want, atol=2e-5, err_msg=name)


def test_every_state_slice_holds_its_quantity(scored_env):
    env, actions = scored_env
    trunk, per_leg = expected_fields(env, actions)
    assert set(STATE_LAYOUT.names) == set(trunk) | set(per_leg) - {"leg_id"}
    state = env.state.numpy()
    for name in STATE_LAYOUT.names:
        got = state[:, STATE_LAYOUT.slice(name)]
        if name in trunk:
            want = trunk[name]
        elif name == "phase":
            want = per_leg[name][:, 0]
        else:
            want = per_leg[name].reshape(N, -1)  # leg-major
        np.testing.assert_allclose(got, want, atol=2e-5, err_msg=name)


def test_dimensions_follow_from_the_layouts():
    assert OBS_DIM == sum(w for _, w, _ in OBS_LAYOUT.fields) == 36
    assert STATE_DIM == sum(w for _, w, _ in STATE_LAYOUT.fields) == 68
    assert OBS_LAYOUT.slice("leg_id") == slice(31, 35)  # the learner finds the agent id by its one-hot columns


def test_docs_show_the_declared_layouts_and_reward_terms():
    text = DOCS.read_text()
    assert OBS_LAYOUT.markdown_table() in text
    assert STATE_LAYOUT.markdown_table() in text
    for term in REWARD_TERMS:
        assert f"| `{term.name}` | {term.weight:g} | {term.meaning} |" in text
