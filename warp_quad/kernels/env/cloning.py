"""Copy evaluated worlds into planning worlds (planning world p clones source world p // copies).

`clone_world_state` copies everything the next control steps read: the simulator state (joint and body state, the
solver's warm start), the episode clock, the centre-of-mass target and the per-episode randomisation (PD gain
scales, joint static errors), plus the last joint targets, actions, RMP choices and centre of mass that the action
layer reads before it measures. `clone_world_model` copies the per-world model parameters that construction
randomises (trunk mass, inertia and COM, friction); the solver must be told about those on the host afterwards.
`start_returns` and `accumulate_return` sum each planning world's reward R over the steps before its episode ends.
"""

import warp as wp


@wp.kernel
def clone_world_state(
    copies: int,
    coords_per_world: int,
    dofs_per_world: int,
    bodies_per_world: int,
    src_joint_q: wp.array(dtype=float),
    src_joint_qd: wp.array(dtype=float),
    src_body_q: wp.array(dtype=wp.transform),
    src_body_qd: wp.array(dtype=wp.spatial_vector),
    src_warmstart: wp.array2d(dtype=float),  # [N, nv] solver acceleration warm start
    src_episode_step: wp.array(dtype=int),
    src_target_origin: wp.array(dtype=wp.vec3),
    src_target_heading: wp.array(dtype=wp.vec3),
    src_stiffness_scale: wp.array(dtype=float),
    src_damping_scale: wp.array(dtype=float),
    src_joint_static_error: wp.array3d(dtype=float),
    src_joint_target: wp.array3d(dtype=float),
    src_last_action: wp.array3d(dtype=float),
    src_choice: wp.array2d(dtype=int),
    src_com: wp.array(dtype=wp.vec3),
    # outputs, one row per planning world
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    warmstart: wp.array2d(dtype=float),
    episode_step: wp.array(dtype=int),
    target_origin: wp.array(dtype=wp.vec3),
    target_heading: wp.array(dtype=wp.vec3),
    stiffness_scale: wp.array(dtype=float),
    damping_scale: wp.array(dtype=float),
    joint_static_error: wp.array3d(dtype=float),
    joint_target: wp.array3d(dtype=float),
    last_action: wp.array3d(dtype=float),
    choice: wp.array2d(dtype=int),
    com: wp.array(dtype=wp.vec3),
):
    p = wp.tid()
    s = p // copies
    for k in range(coords_per_world):
        joint_q[p * coords_per_world + k] = src_joint_q[s * coords_per_world + k]
    for k in range(dofs_per_world):
        joint_qd[p * dofs_per_world + k] = src_joint_qd[s * dofs_per_world + k]
    for k in range(bodies_per_world):
        body_q[p * bodies_per_world + k] = src_body_q[s * bodies_per_world + k]
        body_qd[p * bodies_per_world + k] = src_body_qd[s * bodies_per_world + k]
    for k in range(warmstart.shape[1]):
        warmstart[p, k] = src_warmstart[s, k]
    episode_step[p] = src_episode_step[s]
    target_origin[p] = src_target_origin[s]
    target_heading[p] = src_target_heading[s]
    stiffness_scale[p] = src_stiffness_scale[s]
    damping_scale[p] = src_damping_scale[s]
    com[p] = src_com[s]
    for leg in range(4):
        choice[p, leg] = src_choice[s, leg]
        for j in range(3):
            joint_static_error[p, leg, j] = src_joint_static_error[s, leg, j]
            joint_target[p, leg, j] = src_joint_target[s, leg, j]
            last_action[p, leg, j] = src_last_action[s, leg, j]


@wp.kernel
def clone_world_model(
    copies: int,
    bodies_per_world: int,
    shapes_per_world: int,
    src_body_mass: wp.array(dtype=float),
    src_body_inv_mass: wp.array(dtype=float),
    src_body_inertia: wp.array(dtype=wp.mat33),
    src_body_inv_inertia: wp.array(dtype=wp.mat33),
    src_body_com: wp.array(dtype=wp.vec3),
    src_shape_mu: wp.array(dtype=float),
    # outputs
    body_mass: wp.array(dtype=float),
    body_inv_mass: wp.array(dtype=float),
    body_inertia: wp.array(dtype=wp.mat33),
    body_inv_inertia: wp.array(dtype=wp.mat33),
    body_com: wp.array(dtype=wp.vec3),
    shape_mu: wp.array(dtype=float),
):
    p = wp.tid()
    s = p // copies
    for k in range(bodies_per_world):
        b = p * bodies_per_world + k
        a = s * bodies_per_world + k
        body_mass[b] = src_body_mass[a]
        body_inv_mass[b] = src_body_inv_mass[a]
        body_inertia[b] = src_body_inertia[a]
        body_inv_inertia[b] = src_body_inv_inertia[a]
        body_com[b] = src_body_com[a]
    # robot shapes are laid out world by world (the ground plane comes after every world)
    for k in range(shapes_per_world):
        shape_mu[p * shapes_per_world + k] = src_shape_mu[s * shapes_per_world + k]


@wp.kernel
def start_returns(alive: wp.array(dtype=int), total: wp.array(dtype=float)):
    p = wp.tid()
    alive[p] = 1
    total[p] = 0.0


@wp.kernel
def accumulate_return(
    reward: wp.array2d(dtype=float),  # [P, 4] per-leg rewards; their sum is the paper's R
    done: wp.array(dtype=bool),  # [P] the episode ended this step (the env resets the world)
    alive: wp.array(dtype=int),  # [P] in/out: 1 until the world's episode ends
    total: wp.array(dtype=float),  # [P] in/out: return over the horizon
):
    p = wp.tid()
    if alive[p] == 0:
        return
    total[p] = total[p] + reward[p, 0] + reward[p, 1] + reward[p, 2] + reward[p, 3]
    if done[p]:
        alive[p] = 0
