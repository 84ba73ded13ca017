"""Write assets/anymal_c.xml, our mesh-free ANYmal C, from the figures in docs/ROBOT.md.

Every number below comes from ANYbotics' anymal_c_simple_description URDF, merged into base-aligned bodies as
docs/ROBOT.md describes (that page lists the kinematics, masses and centres of mass; the inertias are only here).
Legs are mirrored with its sign rule (sx = +1 front / -1 hind, sy = +1 left / -1 right). Body frames are
base-aligned, so every joint has zero rpy and the axes are HAA = +x, HFE = +y, KFE = +y on all legs.

    python tools/make_asset.py            # rewrites assets/anymal_c.xml
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from warp_quad.utils.atomic_io import write_text_atomic  # noqa: E402

LEG_SIGNS = {
    "LF": (1, 1),
    "RF": (1, -1),
    "LH": (-1, 1),
    "RH": (-1, -1),
}  # leg -> (fore +1 / hind -1, left +1 / right -1)

BASE_MASS = 26.37317
BASE_COM = (-0.01779, -0.00018, 0.0085)
BASE_INERTIA = (0.216712, 1.785162, 1.833699, 0.009224, 0.058933, -0.000164)  # Ixx Iyy Izz Ixy Ixz Iyz

# per leg, as published (docs/ROBOT.md, "Mass"): mass, COM, (Ixx, Iyy, Izz, Ixy, Ixz, Iyz); the table lists every leg explicitly.
LEG_INERTIALS = {
    "LF": {
        "HIP": (2.781, (0.05666, 0.01739, -0.00046), (0.003296, 0.004938, 0.005833, -0.000045, -0.000098, 0.000136)),
        "THIGH": (3.071, (-0.00005, 0.03081, -0.2457), (0.029904, 0.029564, 0.004861, -0.000044, -0.000094, 0.004142)),
        "SHANK": (0.58842, (0.06125, 0.00546, -0.08066), (0.008810, 0.010161, 0.001550, 0.000054, 0.001819, -0.000023)),
    },
    "RF": {
        "HIP": (2.781, (0.05676, -0.01739, -0.00046), (0.003296, 0.004940, 0.005835, -0.000045, 0.000100, -0.000136)),
        "THIGH": (3.071, (0.00005, -0.03081, -0.2457), (0.029904, 0.029564, 0.004861, -0.000044, 0.000115, -0.004142)),
        "SHANK": (
            0.58842,
            (0.06125, -0.00546, -0.08066),
            (0.008810, 0.010161, 0.001550, -0.000054, 0.001819, 0.000023),
        ),
    },
    "LH": {
        "HIP": (2.781, (-0.05676, 0.01739, -0.00046), (0.003296, 0.004940, 0.005835, -0.000045, -0.000100, 0.000136)),
        "THIGH": (3.071, (-0.00005, 0.03081, -0.2457), (0.029904, 0.029564, 0.004861, -0.000044, -0.000115, 0.004142)),
        "SHANK": (
            0.58842,
            (-0.06125, 0.00546, -0.08066),
            (0.008810, 0.010161, 0.001550, -0.000054, -0.001819, -0.000023),
        ),
    },
    "RH": {
        "HIP": (2.781, (-0.05666, -0.01739, -0.00046), (0.003296, 0.004938, 0.005833, -0.000045, 0.000098, -0.000136)),
        "THIGH": (3.071, (0.00005, -0.03081, -0.2457), (0.029904, 0.029564, 0.004861, -0.000044, 0.000094, -0.004142)),
        "SHANK": (
            0.58842,
            (-0.06125, -0.00546, -0.08066),
            (0.008810, 0.010161, 0.001550, 0.000054, -0.001819, 0.000023),
        ),
    },
}

HAA_RANGE = {1: (-0.72, 0.49), -1: (-0.49, 0.72)}  # by sy: left legs, right legs (docs/ROBOT.md, "Joints")
FLEX_RANGE = (-9.42478, 9.42478)
EFFORT = 80.0
FOOT_RADIUS = 0.03


def fmt(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def inertial(mass, com, inertia) -> str:
    return f'<inertial pos="{fmt(*com)}" mass="{mass:.6g}" fullinertia="{fmt(*inertia)}"/>'


def leg_xml(name: str, sx: int, sy: int, indent: str) -> str:
    inr = LEG_INERTIALS[name]
    haa_lo, haa_hi = HAA_RANGE[sy]
    foot = (sx * 0.08795, sy * 0.01305, -0.31547)
    i1, i2, i3 = indent, indent + "  ", indent + "    "
    return f"""{i1}<body name="{name}_HIP" pos="{fmt(sx * 0.2999, sy * 0.104, 0)}">
{i1}  {inertial(*inr["HIP"])}
{i1}  <joint name="{name}_HAA" axis="1 0 0" range="{fmt(haa_lo, haa_hi)}"/>
{i1}  <body name="{name}_THIGH" pos="{fmt(sx * 0.0599, sy * 0.08381, 0)}">
{i2}  {inertial(*inr["THIGH"])}
{i2}  <joint name="{name}_HFE" axis="0 1 0" range="{fmt(*FLEX_RANGE)}"/>
{i2}  <geom name="{name}_THIGH_capsule" type="capsule" size="0.04" fromto="{fmt(0, sy * 0.03, 0, 0, sy * 0.03, -0.285)}" rgba="0.15 0.15 0.15 1"/>
{i2}  <body name="{name}_SHANK" pos="{fmt(0, sy * 0.1003, -0.285)}">
{i3}  {inertial(*inr["SHANK"])}
{i3}  <joint name="{name}_KFE" axis="0 1 0" range="{fmt(*FLEX_RANGE)}"/>
{i3}  <geom name="{name}_SHANK_capsule" type="capsule" size="0.02" fromto="{fmt(0, sy * 0.013, 0, *foot)}" rgba="0.6 0.6 0.6 1"/>
{i3}  <geom name="{name}_FOOT" type="sphere" size="{FOOT_RADIUS}" pos="{fmt(*foot)}" rgba="0.1 0.1 0.1 1" class="foot"/>
{i3}</body>
{i2}</body>
{i1}</body>"""


def asset_xml() -> str:
    legs = "\n".join(leg_xml(name, sx, sy, "      ") for name, (sx, sy) in LEG_SIGNS.items())
    actuators = "\n".join(
        f'    <motor name="{leg}_{j}" joint="{leg}_{j}" ctrlrange="-{EFFORT:g} {EFFORT:g}" gear="1"/>'
        for leg in LEG_SIGNS
        for j in ("HAA", "HFE", "KFE")
    )
    excludes = "\n".join(f'    <exclude body1="base" body2="{leg}_THIGH"/>' for leg in LEG_SIGNS)
    return f"""<!--
  ANYmal C, mesh-free, written by warp_quad's tools/make_asset.py from the figures gathered in docs/ROBOT.md
  (ANYbotics anymal_c_simple_description: masses, centres of mass, inertias, kinematics and limits).
  13 bodies, 12 hinges; base-aligned body frames (HAA about x, HFE and KFE about y on every leg).
  Collision: trunk box + two side capsules, a capsule per thigh and shank, a sphere per foot.
-->
<mujoco model="anymal_c">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <default>
    <joint damping="0" armature="0" actuatorfrcrange="-{EFFORT:g} {EFFORT:g}"/>
    <geom density="0" friction="1.0 0.005 0.0001" condim="3"/>
    <default class="foot">
      <geom friction="1.0 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.6">
      <freejoint name="root"/>
      {inertial(BASE_MASS, BASE_COM, BASE_INERTIA)}
      <geom name="base_box" type="box" size="0.5245 0.07 0.09" rgba="0.8 0.45 0.1 1"/>
      <geom name="base_capsule_left" type="capsule" size="0.09" fromto="-0.4345 0.07 0 0.4345 0.07 0" rgba="0.8 0.45 0.1 1"/>
      <geom name="base_capsule_right" type="capsule" size="0.09" fromto="-0.4345 -0.07 0 0.4345 -0.07 0" rgba="0.8 0.45 0.1 1"/>
{legs}
    </body>
  </worldbody>
  <contact>
{excludes}
  </contact>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


def main() -> int:
    out = Path(__file__).resolve().parent.parent / "assets" / "anymal_c.xml"
    write_text_atomic(out, asset_xml())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
