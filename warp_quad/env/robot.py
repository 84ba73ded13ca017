"""The ANYmal C asset in Newton: loading, replication over worlds, and index maps by name.

Nothing here uses a hard-coded index: legs, joints, bodies and collision shapes are found by the last
component of their Newton labels (`.../LF_SHANK/LF_KFE` -> `LF_KFE`), and every per-world index map is
checked against world 0 of the finalised model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import newton
import numpy as np
import warp as wp
from newton.solvers import SolverMuJoCo

from warp_quad.kernels.conventions import LEGS

LEG_JOINTS = ("HAA", "HFE", "KFE")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS)
BODY_NAMES = ("base",) + tuple(f"{leg}_{part}" for leg in LEGS for part in ("HIP", "THIGH", "SHANK"))
TRUNK_SHAPES = ("base_box", "base_capsule_left", "base_capsule_right")
TRUNK_CAPSULES = ("base_capsule_left", "base_capsule_right")

# legged_gym / Isaac Lab standing pose (docs/ROBOT.md, "Standing pose and heights"): HFE +-0.4, KFE -+0.8, front/hind.
DEFAULT_JOINT_Q = {
    "HAA": {"F": 0.0, "H": 0.0},
    "HFE": {"F": 0.4, "H": -0.4},
    "KFE": {"F": -0.8, "H": 0.8},
}


class AssetError(ValueError):
    """The asset is missing or does not describe the robot warp_quad expects."""


def _short(label: str) -> str:
    return label.rsplit("/", 1)[-1]


def default_joint_q() -> np.ndarray:
    """Standing pose as [4 legs, 3 joints] in the order LEGS x LEG_JOINTS."""
    return np.array([[DEFAULT_JOINT_Q[j][leg[1]] for j in LEG_JOINTS] for leg in LEGS], dtype=np.float32)


def load_robot_builder(asset: str | Path, self_collisions: bool = True) -> newton.ModelBuilder:
    """One robot in its own ModelBuilder, with MuJoCo custom attributes registered."""
    asset = Path(asset)
    if not asset.is_file():
        raise AssetError(f"asset file not found: {str(asset)!r}")
    builder = newton.ModelBuilder()
    SolverMuJoCo.register_custom_attributes(builder)
    try:
        builder.add_mjcf(
            str(asset),
            floating=True,
            enable_self_collisions=self_collisions,
            ignore_inertial_definitions=False,
        )
    except Exception as err:  # the importer raises many kinds; the user needs the file name
        raise AssetError(f"could not load asset {str(asset)!r}: {err}") from err
    # Joint torques come from our own PD kernel through Control.joint_f; no solver-side drives.
    for i in range(len(builder.joint_target_ke)):
        builder.joint_target_ke[i] = 0.0
        builder.joint_target_kd[i] = 0.0
    return builder


@dataclass
class RobotGeometry:
    """Leg kinematics and collision capsules in base-aligned body frames, per leg in LEGS order.

    Points are [4, 3] float32 arrays, radii [4]; trunk capsules are [2, 3] / [2]. Frames: HAA origin in the base
    frame, HFE origin in the hip frame, KFE origin in the thigh frame, thigh capsule in the thigh frame, shank
    capsule and foot sphere in the shank frame. Joint axes are HAA = +x, HFE = KFE = +y (checked on load).
    """

    haa_origin: np.ndarray
    hfe_origin: np.ndarray
    kfe_origin: np.ndarray
    foot_center: np.ndarray
    foot_radius: np.ndarray
    thigh_a: np.ndarray
    thigh_b: np.ndarray
    thigh_radius: np.ndarray
    shank_a: np.ndarray
    shank_b: np.ndarray
    shank_radius: np.ndarray
    trunk_a: np.ndarray
    trunk_b: np.ndarray
    trunk_radius: np.ndarray

    @classmethod
    def from_parts(cls, haa, hfe, kfe, foot_center, foot_radius, thigh, shank, trunk) -> RobotGeometry:
        """From per-leg rows (joint origins, foot centres and radii) and capsules as (a, b, radius) rows."""
        f32 = lambda rows: np.asarray(rows, dtype=np.float32)  # noqa: E731
        capsules = {}
        for name, rows in (("thigh", thigh), ("shank", shank), ("trunk", trunk)):
            capsules |= {
                f"{name}_a": f32([c[0] for c in rows]),
                f"{name}_b": f32([c[1] for c in rows]),
                f"{name}_radius": f32([c[2] for c in rows]),
            }
        return cls(
            haa_origin=f32(haa),
            hfe_origin=f32(hfe),
            kfe_origin=f32(kfe),
            foot_center=f32(foot_center),
            foot_radius=f32(foot_radius),
            **capsules,
        )


class RobotLayout:
    """Per-world index maps of a finalised multi-world model holding one robot per world."""

    def __init__(self, model: newton.Model):
        self.num_worlds = model.world_count
        if self.num_worlds < 1:
            raise AssetError("the model holds no world")
        self.coords_per_world = model.joint_coord_count // self.num_worlds
        self.dofs_per_world = model.joint_dof_count // self.num_worlds
        self.bodies_per_world = model.body_count // self.num_worlds
        self.joints_per_world = model.joint_count // self.num_worlds

        joint_labels = [_short(s) for s in model.joint_label[: self.joints_per_world]]
        body_labels = [_short(s) for s in model.body_label[: self.bodies_per_world]]
        shape_world = model.shape_world.numpy()
        world0_shapes = np.flatnonzero(shape_world == 0)
        shape_labels = {_short(model.shape_label[i]): int(i) for i in world0_shapes}
        self._check_replicated(model, joint_labels, body_labels)

        missing = [n for n in JOINT_NAMES if n not in joint_labels]
        if missing:
            raise AssetError(f"asset lacks joint(s) {missing}; it has {joint_labels}")
        missing = [n for n in BODY_NAMES if n not in body_labels]
        if missing:
            raise AssetError(f"asset lacks body(ies) {missing}; it has {body_labels}")
        leg_shapes = [f"{leg}_{part}" for leg in LEGS for part in ("THIGH_capsule", "SHANK_capsule", "FOOT")]
        missing = [n for n in (*TRUNK_SHAPES, *leg_shapes) if n not in shape_labels]
        if missing:
            raise AssetError(f"asset lacks collision shape(s) {missing}; it has {sorted(shape_labels)}")

        q_start = model.joint_q_start.numpy()
        qd_start = model.joint_qd_start.numpy()
        joint_index = {name: joint_labels.index(name) for name in JOINT_NAMES}
        self.joint_coord = np.array([[q_start[joint_index[f"{l}_{j}"]] for j in LEG_JOINTS] for l in LEGS], np.int32)
        self.joint_dof = np.array([[qd_start[joint_index[f"{l}_{j}"]] for j in LEG_JOINTS] for l in LEGS], np.int32)
        free = [
            i for i, t in enumerate(model.joint_type.numpy()[: self.joints_per_world]) if t == newton.JointType.FREE
        ]
        if len(free) != 1:
            raise AssetError(f"expected one floating base joint, found {len(free)}")
        self.root_coord = int(q_start[free[0]])
        self.root_dof = int(qd_start[free[0]])

        self.base_body = body_labels.index("base")
        self.leg_bodies = np.array(
            [[body_labels.index(f"{l}_{p}") for p in ("HIP", "THIGH", "SHANK")] for l in LEGS], np.int32
        )
        self.shape_index = shape_labels
        self.trunk_shapes = np.array([shape_labels[n] for n in TRUNK_SHAPES], np.int32)
        self.leg_shapes = np.array(
            [[shape_labels[f"{l}_{p}"] for p in ("THIGH_capsule", "SHANK_capsule", "FOOT")] for l in LEGS], np.int32
        )
        self.foot_shapes = self.leg_shapes[:, 2].copy()
        self.shapes_per_world = len(world0_shapes)
        self._check_axes(model, joint_index)

    def _check_replicated(self, model, joint_labels, body_labels):
        if model.joint_count % self.num_worlds or model.body_count % self.num_worlds:
            raise AssetError("worlds do not hold the same robot")
        last = self.num_worlds - 1
        offset = last * self.bodies_per_world
        tail = [_short(s) for s in model.body_label[offset : offset + self.bodies_per_world]]
        if tail != body_labels:
            raise AssetError("bodies of the last world are not laid out like world 0")

    def _check_axes(self, model, joint_index):
        axes = model.joint_axis.numpy()
        expected = {"HAA": (1.0, 0.0, 0.0), "HFE": (0.0, 1.0, 0.0), "KFE": (0.0, 1.0, 0.0)}
        for name, j in joint_index.items():
            dof = model.joint_qd_start.numpy()[j]
            axis = axes[dof]
            if not np.allclose(axis, expected[name.split("_")[1]], atol=1e-6):
                raise AssetError(f"joint {name} has axis {axis.tolist()}; warp_quad expects base-aligned frames")

    def leg_geometry(self, model: newton.Model) -> RobotGeometry:
        """Read the leg kinematics and capsules of world 0 from the model (joint frames and shape transforms)."""
        X_p = model.joint_X_p.numpy()
        joint_labels = [_short(s) for s in model.joint_label[: self.joints_per_world]]
        shape_tf = model.shape_transform.numpy()
        shape_scale = model.shape_scale.numpy()

        def origin(leg, j):
            return X_p[joint_labels.index(f"{leg}_{j}")][:3]

        def capsule(name):
            i = self.shape_index[name]
            pos, quat = shape_tf[i][:3], shape_tf[i][3:]
            half = float(shape_scale[i][1])
            axis = np.array(wp.quat_rotate(wp.quat(*quat.tolist()), wp.vec3(0.0, 0.0, 1.0)))
            return pos - half * axis, pos + half * axis, float(shape_scale[i][0])

        thigh = [capsule(f"{l}_THIGH_capsule") for l in LEGS]
        shank = [capsule(f"{l}_SHANK_capsule") for l in LEGS]
        trunk = [capsule(n) for n in TRUNK_CAPSULES]
        feet = [self.shape_index[f"{l}_FOOT"] for l in LEGS]
        return RobotGeometry.from_parts(
            haa=[origin(l, "HAA") for l in LEGS],
            hfe=[origin(l, "HFE") for l in LEGS],
            kfe=[origin(l, "KFE") for l in LEGS],
            foot_center=[shape_tf[i][:3] for i in feet],
            foot_radius=[shape_scale[i][0] for i in feet],
            thigh=thigh,
            shank=shank,
            trunk=trunk,
        )


def standing_base_height(geometry: RobotGeometry, joint_q: np.ndarray | None = None) -> float:
    """Height of the base origin with all foot spheres on flat ground in the given leg pose (numpy FK)."""
    q = default_joint_q() if joint_q is None else np.asarray(joint_q)
    lowest = []
    for i in range(4):
        haa, hfe, kfe = q[i]
        rx = _rot_x(haa)
        r1 = rx @ _rot_y(hfe)
        r2 = r1 @ _rot_y(kfe)
        foot = (
            geometry.haa_origin[i]
            + rx @ geometry.hfe_origin[i]
            + r1 @ geometry.kfe_origin[i]
            + r2 @ geometry.foot_center[i]
        )
        lowest.append(foot[2] - geometry.foot_radius[i])
    return float(-min(lowest))


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
