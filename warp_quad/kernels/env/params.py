"""What the environment's kernels know about the robot, the task and the actuators: structs built once per env.

Launches pass these structs plus the buffers that change, so a kernel signature and the Python side that fills
it cannot drift apart (`warp_quad.env.kernel_args` builds them). Array members are references to buffers
allocated once; a host-side change of their contents (model randomisation) needs no new struct.
"""

import warp as wp


@wp.struct
class Robot:
    """Per-world strides and index maps of the replicated robot (indices are local to a world), its standing pose,
    and the model arrays the measurements read (indexed by global body / shape)."""

    coords_per_world: int
    dofs_per_world: int
    bodies_per_world: int
    shapes_per_world: int
    root_coord: int  # first coordinate of the floating base (x, y, z, qx, qy, qz, qw)
    root_dof: int
    base_body: int
    leg_coord: wp.array2d(dtype=int)  # [4, 3] coordinate of each leg joint (HAA, HFE, KFE)
    leg_dof: wp.array2d(dtype=int)  # [4, 3] dof of each leg joint
    leg_shapes: wp.array2d(dtype=int)  # [4, 3] thigh, shank, foot collision shapes
    trunk_shapes: wp.array(dtype=int)  # trunk collision shapes
    default_q: wp.array2d(dtype=float)  # [4, 3] standing pose [rad]
    body_mass: wp.array(dtype=float)
    body_com: wp.array(dtype=wp.vec3)
    shape_body: wp.array(dtype=int)
    shape_transform: wp.array(dtype=wp.transform)
    shape_type: wp.array(dtype=int)
    shape_scale: wp.array(dtype=wp.vec3)


@wp.struct
class TaskParams:
    """The task (targets, posture, terminations), the episode clock and the reward weights in REWARD_TERMS order."""

    penalised: wp.vec4  # 1 for legs penalised for touching the ground, LEGS order
    posture_axis: wp.vec3  # trunk-frame axis that should point along world z
    target_speed: float  # [m/s] along the heading at reset
    gap_decay: float  # gamma_r
    contact_height: float  # [m] a shape below this touches the ground
    min_base_height: float  # [m]
    max_tilt: float  # [rad], 0 disables
    end_on_penalised_contact: int  # 1: a penalised leg touching the ground ends the episode as a fall
    contact_grace_steps: int  # ... from this control step of the episode on (0: from the first)
    end_on_thigh_contact: int  # 1: a thigh (the knee) touching the ground ends the episode as a fall
    control_dt: float  # [s]
    max_episode_steps: int
    max_body_speed: float  # [m/s or rad/s] faster bodies count as diverged
    reward_weights: wp.array(dtype=float)  # [K]
    failure_lift: int  # 1: a failed leg is penalised from its failure on (task.failure_mode "lift")
    obs_dim: int  # per-agent observation width: wider than OBS_DIM when it ends with the failed-leg flags
    state_dim: int  # critic state width


@wp.struct
class ActuationParams:
    """Actions to joint targets, and the PD law."""

    action_scale: float  # [rad per unit action]
    clip_actions: float
    stiffness: float  # [Nm/rad]
    damping: float  # [Nm s/rad]
    effort_limit: float  # [Nm]
    joint_dynamic_error: float  # relative, redrawn every control step; 0 disables
    limp: int  # 1: a failed leg gets no actuator torque, only passive damping (task.failure_mode "limp")
    limp_damping: float  # [Nm s/rad]
    seed: int
    world_offset: int  # global index of world 0 (batched evaluation)
