"""Render one time code of a warp_quad gait stage to a PNG with matplotlib (a quick look without usdview).

    python tools/render_usd_frame.py gait.usda --time 100 --out frame.png

Reads the stage back with pxr: capsules are drawn as thick segments, spheres as dots, cubes as wire
boxes, each in its displayColor at that time code (so the foot contact markers show red / green).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from pxr import Gf, Usd, UsdGeom

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from warp_quad.utils.atomic_io import atomic_path  # noqa: E402


def _color(gprim, time):
    value = gprim.GetDisplayColorAttr().Get(time)
    return tuple(value[0]) if value else (0.5, 0.5, 0.5)


def render(stage_path: str, time_code: float, out: str, elevation: float = 20.0, azimuth: float = -60.0) -> Path:
    stage = Usd.Stage.Open(stage_path)
    if stage is None:
        raise SystemExit(f"{stage_path}: not a readable USD stage")
    time = Usd.TimeCode(time_code)
    cache = UsdGeom.XformCache(time)
    figure = Figure(figsize=(8, 6))
    FigureCanvasAgg(figure)
    axis = figure.add_subplot(projection="3d")
    points = []
    for prim in stage.Traverse():
        if prim.GetPath().pathString.startswith("/World/Ground"):
            continue
        world = cache.GetLocalToWorldTransform(prim)
        if prim.IsA(UsdGeom.Capsule):
            capsule = UsdGeom.Capsule(prim)
            half = capsule.GetHeightAttr().Get(time) / 2
            ends = np.array([world.Transform(Gf.Vec3d(0, 0, s * half)) for s in (-1, 1)])
            width = 300 * capsule.GetRadiusAttr().Get(time)
            axis.plot(*ends.T, color=_color(capsule, time), linewidth=width, solid_capstyle="round")
            points.append(ends)
        elif prim.IsA(UsdGeom.Sphere):
            sphere = UsdGeom.Sphere(prim)
            centre = np.array(world.Transform(Gf.Vec3d(0, 0, 0)))
            size = (2000 * sphere.GetRadiusAttr().Get(time)) ** 2 / 40
            axis.scatter(*centre, s=size, color=_color(sphere, time), depthshade=False)
            points.append(centre[None])
        elif prim.IsA(UsdGeom.Cube):
            cube = UsdGeom.Cube(prim)
            corners = {c: np.array(world.Transform(Gf.Vec3d(*c))) for c in itertools.product((-0.5, 0.5), repeat=3)}
            for a, b in itertools.combinations(corners, 2):
                if sum(x != y for x, y in zip(a, b)) == 1:  # cube edges differ in one coordinate
                    axis.plot(*np.array([corners[a], corners[b]]).T, color=_color(cube, time), linewidth=1.5)
            points.append(np.array(list(corners.values())))
    cloud = np.concatenate(points)
    low, high = cloud.min(0) - 0.15, cloud.max(0) + 0.15
    low[2] = 0.0  # the ground
    axis.set_xlim(low[0], high[0])
    axis.set_ylim(low[1], high[1])
    axis.set_zlim(low[2], high[2])
    axis.set_box_aspect(tuple(high - low))  # one metre is as long on every axis
    axis.view_init(elev=elevation, azim=azimuth)
    axis.set_xlabel("x [m]")
    axis.set_ylabel("y [m]")
    axis.set_zlabel("z [m]")
    seconds = (time_code - stage.GetStartTimeCode()) / stage.GetTimeCodesPerSecond()
    axis.set_title(f"{Path(stage_path).name}, time code {time_code:g} ({seconds:.2f} s)")
    out = Path(out)
    with atomic_path(out) as temp:
        figure.savefig(temp, format="png", dpi=120)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage")
    parser.add_argument("--time", type=float, default=0.0, help="time code to draw")
    parser.add_argument("--out", default="frame.png")
    parser.add_argument("--elevation", type=float, default=20.0)
    parser.add_argument("--azimuth", type=float, default=-60.0)
    args = parser.parse_args()
    print(render(args.stage, args.time, args.out, args.elevation, args.azimuth))


if __name__ == "__main__":
    main()
