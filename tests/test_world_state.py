"""The per-world state structs: every field is snapshot and restored by get_state / set_state and copied by a
world clone, without either naming the fields; the snapshot keys (the checkpoints' env_state) stay as they were."""

import dataclasses

import numpy as np
import pytest

from warp_quad.env.config import ActionConfig, EnvConfig
from warp_quad.env.model import solver_warm_start
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.kernels.env.world_state import WORLD_STATE, StepOutputs

SIM = ("joint_q", "joint_qd", "body_q", "body_qd")
# the env_state keys of checkpoints written before the state structs (a checkpoint must still restore)
SNAPSHOT_KEYS = (
    {
        f"buffer/{name}"
        for name in (
            "actions",
            "choice",
            "applied_choice",
            "joint_target",
            "last_action",
            "joint_static_error",
            "joint_error_scale",
            "stiffness_scale",
            "damping_scale",
            "step_counter",
            "com",
            "com_vel",
            "foot_contact",
            "leg_contact",
            "thigh_contact",
            "trunk_lowest",
            "diverged",
            "target_origin",
            "target_heading",
            "episode_step",
            "episode_count",
            "obs",
            "state",
            "terminal_obs",
            "terminal_state",
            "reward",
            "reward_terms",
            "com_error",
            "com_target",
            "foot_contact_out",
            "leg_contact_out",
            "thigh_contact_out",
            "failed_legs_out",
            "failure_step",
            "failure_legs",
            "terminated",
            "truncated",
            "episode_length",
            "diverged_resets",
            "nonfinite_actions",
            "invalid_choices",
            "contact_overflow",
            "done_mask",
            "all_worlds_mask",
        )
    }
    | {f"sim/{name}" for name in (*SIM, "joint_f")}
    | {"solver/qacc_warmstart"}
)


@pytest.fixture(scope="module")
def config():
    return EnvConfig(task="walk3", num_envs=2, device="cpu", seed=5, action=ActionConfig(mode="ours"))


def _scramble(env, seed):
    """Distinct values in every per-world state field and the simulator state, as a host array per name."""
    rng = np.random.default_rng(seed)
    values = {}
    for name, array in [
        *env.buffers.world_state().items(),
        *((n, getattr(env.state_0, n)) for n in SIM),
        ("qacc_warmstart", solver_warm_start(env.solver)),
    ]:
        shape = array.numpy().shape
        value = rng.integers(0, 2, shape) if array.dtype == bool else rng.integers(1, 1000, shape)
        values[name] = value.astype(array.numpy().dtype)
        array.assign(values[name])
    return values


def test_the_structs_name_every_field_once():
    names = [name for struct in (*WORLD_STATE, StepOutputs) for name in struct.vars]
    assert len(names) == len(set(names))  # the snapshot and the torch views key them by name


def test_snapshot_round_trip_covers_every_struct_field(config):
    env = QuadrupedEnv(config)
    env.reset()
    values = _scramble(env, seed=0)
    snapshot = env.get_state()
    assert set(snapshot) == SNAPSHOT_KEYS
    for struct in (*WORLD_STATE, StepOutputs):
        assert {f"buffer/{name}" for name in struct.vars if name != "done"} <= set(snapshot), struct.key
    other = QuadrupedEnv(config)
    other.reset()
    other.set_state(snapshot)
    for name, array in other.buffers.world_state().items():
        np.testing.assert_array_equal(array.numpy(), values[name], err_msg=name)
    for name in SIM:
        np.testing.assert_array_equal(getattr(other.state_0, name).numpy(), values[name], err_msg=name)
    restored = other.get_state()
    for key, value in snapshot.items():
        np.testing.assert_array_equal(restored[key], value, err_msg=key)


def test_clone_copies_every_struct_field_and_the_simulator_state(config):
    source = QuadrupedEnv(config)
    planning = QuadrupedEnv(dataclasses.replace(config, num_envs=6))
    source.reset()
    planning.reset()
    values = _scramble(source, seed=1)
    counter = planning.buffers.step_counter.numpy().copy()
    planning.clone_worlds_from(source, copies=3)
    for name, array in planning.buffers.world_state().items():
        np.testing.assert_array_equal(array.numpy(), np.repeat(values[name], 3, axis=0), err_msg=name)
    for name in SIM:
        got = getattr(planning.state_0, name).numpy().reshape(6, -1)
        np.testing.assert_array_equal(got, np.repeat(values[name].reshape(2, -1), 3, axis=0), err_msg=name)
    np.testing.assert_array_equal(
        solver_warm_start(planning.solver).numpy(), np.repeat(values["qacc_warmstart"], 3, axis=0)
    )
    np.testing.assert_array_equal(planning.buffers.step_counter.numpy(), counter)  # shared by all worlds: kept
    with pytest.raises(ValueError, match="expected 2 x 2"):
        planning.clone_worlds_from(source, copies=2)
