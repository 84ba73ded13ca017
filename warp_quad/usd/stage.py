"""OpenUSD stage of captured gaits (pxr from usd-core), independent of the simulator.

Conventions are those of the asset and of Warp: Z up, metres, body poses as position + quaternion
(x, y, z, w) in the world frame, a capsule as a radius plus the segment between two points in its body
frame, a box as its centre, orientation and full edge lengths, a sphere as centre and radius.

Stage layout (time code i = capture sample i; timeCodesPerSecond = framesPerSecond = capture rate)::

    /World                                 default prim, Z up, metersPerUnit 1
      Ground                               Mesh quad at z = 0
      robot_<k>                            Xform, static translate = side-by-side offset of robot k;
                                           with failed_legs a custom bool warp_quad:failed:<leg> per leg,
                                           time-sampled where the leg fails (else False, unsampled)
        <body>                             Xform per body, time-sampled translate + orient (the input poses)
          <shape>                          Capsule (axis Z) / Cube (scaled) / Sphere with displayColor,
                                           time-sampled failed_color from the frame its leg has failed
          <leg>_contact                    foot contact marker (Sphere), displayColor red = touching, green = not
        com_target                         Sphere, time-sampled translate (COM target)

Task, method, checkpoint and seed go into the root layer's customLayerData.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdUtils, Vt

from warp_quad.utils.atomic_io import atomic_path

CONTACT_COLOR = (1.0, 0.0, 0.0)  # red: foot on the ground (the paper's Figure 7)
NO_CONTACT_COLOR = (0.0, 1.0, 0.0)  # green: foot in the air
COM_TARGET_COLOR = (1.0, 0.85, 0.0)
GROUND_COLOR = (0.55, 0.57, 0.6)
DEFAULT_SHAPE_COLOR = (0.5, 0.5, 0.5)
FAILED_ATTRIBUTE = "warp_quad:failed"  # robot_<k>'s bool warp_quad:failed:<leg>: the leg had failed by this sample
FORMATS = (".usda", ".usdc", ".usdz")


@dataclass(frozen=True)
class CapsuleShape:
    """Capsule of ``radius`` around the segment a -> b, in the frame of ``body``."""

    name: str
    body: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    color: tuple[float, float, float] = DEFAULT_SHAPE_COLOR


@dataclass(frozen=True)
class BoxShape:
    """Box with full edge lengths ``size`` centred at ``pos``, rotated by ``quat`` (xyzw), in ``body``'s frame."""

    name: str
    body: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    size: tuple[float, float, float]
    color: tuple[float, float, float] = DEFAULT_SHAPE_COLOR


@dataclass(frozen=True)
class SphereShape:
    name: str
    body: str
    center: tuple[float, float, float]
    radius: float
    color: tuple[float, float, float] = DEFAULT_SHAPE_COLOR


Shape = CapsuleShape | BoxShape | SphereShape


@dataclass(frozen=True)
class FootMarker:
    """Contact marker of one foot: a sphere at ``center`` in ``body``'s frame."""

    leg: str
    body: str
    center: tuple[float, float, float]
    radius: float


def _array(value, name: str, shape: tuple, dtype=np.float64) -> np.ndarray:
    """Check an input array's shape (None = any size) and finiteness; name it in the error."""
    array = np.asarray(value.detach().cpu().numpy() if hasattr(value, "detach") else value)
    if array.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, array.shape)):
        expected = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"
        raise ValueError(f"{name}: expected shape {expected}, got {list(array.shape)}")
    if dtype is bool:
        if array.dtype != np.bool_ and not np.isin(array, (0, 1)).all():
            raise ValueError(f"{name}: expected booleans, got values {np.unique(array)[:8].tolist()}")
        return array.astype(bool)
    array = array.astype(dtype)
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0].tolist()
        raise ValueError(f"{name}: non-finite value at index {bad}")
    return array


def _identifier(name: str, what: str) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what}: expected a non-empty name, got {name!r}")
    return Tf.MakeValidIdentifier(name)


def _quat_z_to(direction: np.ndarray) -> Gf.Quatd:
    """Rotation taking +Z onto ``direction`` (identity for a zero vector)."""
    length = float(np.linalg.norm(direction))
    if length < 1e-12:
        return Gf.Quatd(1.0, 0.0, 0.0, 0.0)
    rotation = Gf.Rotation(Gf.Vec3d(0.0, 0.0, 1.0), Gf.Vec3d(*(direction / length).tolist()))
    return Gf.Quatd(rotation.GetQuat())


def _color_value(color) -> Vt.Vec3fArray:
    """A displayColor value: one RGB for the whole gprim."""
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, color))])


def _set_color(gprim: UsdGeom.Gprim, color) -> None:
    gprim.CreateDisplayColorAttr(_color_value(color))


def _set_extent(boundable: UsdGeom.Boundable) -> None:
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(boundable, Usd.TimeCode.Default())
    if extent is not None:
        boundable.CreateExtentAttr(extent)


def _define_shape(stage: Usd.Stage, parent: Sdf.Path, shape: Shape) -> Usd.Prim:
    path = parent.AppendChild(_identifier(shape.name, "shape"))
    if isinstance(shape, CapsuleShape):
        a, b = np.asarray(shape.a, float), np.asarray(shape.b, float)
        if not shape.radius > 0:
            raise ValueError(f"shape {shape.name!r}: capsule radius must be > 0, got {shape.radius}")
        geom = UsdGeom.Capsule.Define(stage, path)
        geom.CreateAxisAttr(UsdGeom.Tokens.z)
        geom.CreateRadiusAttr(float(shape.radius))
        geom.CreateHeightAttr(float(np.linalg.norm(b - a)))
        geom.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*((a + b) / 2).tolist()))
        geom.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(_quat_z_to(b - a))
    elif isinstance(shape, BoxShape):
        if not all(s > 0 for s in shape.size):
            raise ValueError(f"shape {shape.name!r}: box size must be > 0, got {list(shape.size)}")
        x, y, z, w = map(float, shape.quat)
        geom = UsdGeom.Cube.Define(stage, path)
        geom.CreateSizeAttr(1.0)
        geom.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, shape.pos)))
        geom.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Quatd(w, x, y, z).GetNormalized())
        geom.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, shape.size)))
    elif isinstance(shape, SphereShape):
        if not shape.radius > 0:
            raise ValueError(f"shape {shape.name!r}: sphere radius must be > 0, got {shape.radius}")
        geom = UsdGeom.Sphere.Define(stage, path)
        geom.CreateRadiusAttr(float(shape.radius))
        geom.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, shape.center)))
    else:
        raise TypeError(f"shape {shape!r}: expected CapsuleShape, BoxShape or SphereShape")
    _set_color(geom, shape.color)
    _set_extent(geom)
    return geom.GetPrim()


def _define_ground(stage: Usd.Stage, path: Sdf.Path, half_x: float, half_y: float, centre_y: float) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    corners = [
        (-half_x, centre_y - half_y),
        (half_x, centre_y - half_y),
        (half_x, centre_y + half_y),
        (-half_x, centre_y + half_y),
    ]
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(x, y, 0.0) for x, y in corners]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4]))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2, 3]))
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * 4))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateDoubleSidedAttr(True)
    _set_color(mesh, GROUND_COLOR)
    _set_extent(mesh)


def build_stage(
    *,
    body_names: Sequence[str],
    shapes: Sequence[Shape],
    body_poses,
    com_targets=None,
    foot_contact=None,
    foot_markers: Sequence[FootMarker] = (),
    capture_rate: float,
    metadata: dict | None = None,
    spacing: float = 1.5,
    ground: bool = True,
    com_marker_radius: float = 0.03,
    failed_legs=None,
    leg_bodies: dict[str, Sequence[str]] | None = None,
    failed_color: tuple[float, float, float] | None = None,
) -> Usd.Stage:
    """An in-memory stage of K robots over T samples.

    body_poses [T, K, B, 7] world poses (pos, quat xyzw) of the B bodies named by ``body_names``;
    com_targets [T, K, 3] world COM targets; foot_contact [T, K, len(foot_markers)] bool. Robot k is
    placed at (0, k * spacing, 0) (its poses are relative to that offset; spacing 0 keeps world poses).
    failed_legs [T, K, len(leg_bodies)] bool (the failure tasks): leg j of robot k had failed by sample t;
    ``leg_bodies`` maps each leg (in failed_legs' column order) to the bodies whose shapes are drawn in
    ``failed_color`` from then on. Only a leg that fails gets time samples; without failed_legs nothing is written.
    """
    body_names = list(body_names)
    if not body_names:
        raise ValueError("body_names: need at least one body")
    if len(set(body_names)) != len(body_names):
        raise ValueError(f"body_names: duplicate names in {body_names}")
    poses = _array(body_poses, "body_poses", (None, None, len(body_names), 7))
    horizon, robots = poses.shape[:2]
    if horizon < 1 or robots < 1:
        raise ValueError(f"body_poses: need at least one sample and one robot, got shape {list(poses.shape)}")
    norms = np.linalg.norm(poses[..., 3:], axis=-1)
    if np.abs(norms - 1.0).max() > 1e-3:
        t, k, b = np.unravel_index(np.abs(norms - 1.0).argmax(), norms.shape)
        raise ValueError(
            f"body_poses: quaternion of body {body_names[b]!r} (sample {t}, robot {k}) has norm "
            f"{norms[t, k, b]:.6f}, expected unit quaternions (x, y, z, w)"
        )
    if com_targets is not None:
        com_targets = _array(com_targets, "com_targets", (horizon, robots, 3))
    foot_markers = list(foot_markers)
    if foot_contact is not None:
        foot_contact = _array(foot_contact, "foot_contact", (horizon, robots, len(foot_markers)), dtype=bool)
    if not (isinstance(capture_rate, (int, float)) and np.isfinite(capture_rate) and capture_rate > 0):
        raise ValueError(f"capture_rate: must be a positive number of samples per second, got {capture_rate!r}")
    leg_bodies = {str(leg): list(bodies) for leg, bodies in (leg_bodies or {}).items()}
    if failed_legs is not None:
        if not leg_bodies:
            raise ValueError("failed_legs: needs leg_bodies (each leg's bodies, in failed_legs' column order)")
        failed_legs = _array(failed_legs, "failed_legs", (horizon, robots, len(leg_bodies)), dtype=bool)
        color = np.asarray(failed_color if failed_color is not None else (), dtype=np.float64)
        if color.shape != (3,) or not np.isfinite(color).all():
            raise ValueError(f"failed_color: expected an RGB triple with failed_legs, got {failed_color!r}")
        cyan = _color_value(color)
    unknown = sorted({s.body for s in shapes} - set(body_names)) + sorted(
        {m.body for m in foot_markers} - set(body_names)
    )
    unknown += sorted({b for bodies in leg_bodies.values() for b in bodies} - set(body_names))
    if unknown:
        raise ValueError(f"shapes/foot_markers/leg_bodies name unknown body(ies) {unknown}; bodies are {body_names}")

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(horizon - 1)
    stage.SetTimeCodesPerSecond(float(capture_rate))
    stage.SetFramesPerSecond(float(capture_rate))
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    layer_data = {
        "generator": "warp_quad.usd.stage",
        "capture_rate_hz": float(capture_rate),
        "robots": int(robots),
        "samples": int(horizon),
    }
    for key, value in (metadata or {}).items():
        layer_data[str(key)] = (
            "" if value is None else value if isinstance(value, (bool, int, float, str)) else str(value)
        )
    stage.GetRootLayer().customLayerData = layer_data

    if ground:
        extent = float(np.abs(poses[..., :2]).max()) + 2.0
        _define_ground(
            stage, Sdf.Path("/World/Ground"), extent, extent + spacing * (robots - 1) / 2, spacing * (robots - 1) / 2
        )

    identifiers = [_identifier(n, "body") for n in body_names]
    if len(set(identifiers)) != len(identifiers):
        raise ValueError(f"body_names: names {body_names} collide as USD identifiers {identifiers}")
    body_index = {n: i for i, n in enumerate(body_names)}
    # Define every prim first (composition needs each definition), then author the time samples in one
    # Sdf.ChangeBlock (one change notification instead of one per sample).
    samples = []  # (attribute, [T] values)
    red, green = _color_value(CONTACT_COLOR), _color_value(NO_CONTACT_COLOR)
    for k in range(robots):
        robot_path = Sdf.Path(f"/World/robot_{k}")
        robot = UsdGeom.Xform.Define(stage, robot_path)
        robot.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(0.0, k * float(spacing), 0.0))
        for b, identifier in enumerate(identifiers):
            body = UsdGeom.Xform.Define(stage, robot_path.AppendChild(identifier))
            translate = body.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
            orient = body.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
            samples.append((translate.GetAttr(), [Gf.Vec3d(*p) for p in poses[:, k, b, :3].tolist()]))
            samples.append((orient.GetAttr(), [Gf.Quatd(w, x, y, z) for x, y, z, w in poses[:, k, b, 3:].tolist()]))
        shape_prims = [
            (shape, _define_shape(stage, robot_path.AppendChild(identifiers[body_index[shape.body]]), shape))
            for shape in shapes
        ]
        if failed_legs is not None:
            for j, (leg, bodies) in enumerate(leg_bodies.items()):
                attribute = robot.GetPrim().CreateAttribute(
                    f"{FAILED_ATTRIBUTE}:{_identifier(leg, 'leg')}", Sdf.ValueTypeNames.Bool, custom=True
                )
                attribute.Set(False)
                failed = failed_legs[:, k, j].tolist()
                if not any(failed):
                    continue  # a leg that never fails keeps its colours and gets no samples
                samples.append((attribute, failed))
                for shape, prim in shape_prims:
                    if shape.body in bodies:
                        normal = _color_value(shape.color)
                        colours = [cyan if f else normal for f in failed]
                        samples.append((UsdGeom.Gprim(prim).GetDisplayColorAttr(), colours))
        for f, marker in enumerate(foot_markers):
            path = robot_path.AppendChild(identifiers[body_index[marker.body]]).AppendChild(
                _identifier(f"{marker.leg}_contact", "foot marker")
            )
            sphere = UsdGeom.Sphere.Define(stage, path)
            sphere.CreateRadiusAttr(float(marker.radius))
            sphere.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, marker.center)))
            _set_extent(sphere)
            color = sphere.CreateDisplayColorAttr()
            if foot_contact is None:
                color.Set(green)
            else:
                samples.append((color, [red if c else green for c in foot_contact[:, k, f].tolist()]))
        if com_targets is not None:
            marker = UsdGeom.Sphere.Define(stage, robot_path.AppendChild("com_target"))
            marker.CreateRadiusAttr(float(com_marker_radius))
            _set_color(marker, COM_TARGET_COLOR)
            _set_extent(marker)
            translate = marker.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
            samples.append((translate.GetAttr(), [Gf.Vec3d(*p) for p in com_targets[:, k].tolist()]))
    with Sdf.ChangeBlock():
        for attribute, values in samples:
            for t, value in enumerate(values):
                attribute.Set(value, t)
    return stage


def save_stage(stage: Usd.Stage, path: str | os.PathLike) -> Path:
    """Write ``stage`` to .usda / .usdc / .usdz by extension, atomically (warp_quad.utils.atomic_io)."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"output {str(target)!r}: unknown USD extension {target.suffix!r}; use one of {FORMATS}")
    with atomic_path(target) as written:  # keeps the extension, from which USD picks the format
        if suffix == ".usdz":
            with tempfile.TemporaryDirectory() as scratch:  # the package's one layer, named after the target
                layer_file = Path(scratch) / f"{target.stem}.usdc"
                if not stage.GetRootLayer().Export(str(layer_file)):
                    raise OSError(f"could not write USD layer {layer_file}")
                if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_file)), str(written)):
                    raise OSError(f"could not package {layer_file} into {target}")
        elif not stage.GetRootLayer().Export(str(written)):
            raise OSError(f"could not write USD layer {target}")
    return target


def write_stage(path: str | os.PathLike, **kwargs) -> Path:
    """build_stage(**kwargs) then save_stage(path)."""
    return save_stage(build_stage(**kwargs), path)


def validation_errors(path: str | os.PathLike) -> list[str]:
    """Errors the OpenUSD validators find in the stage file at ``path`` (empty list = compliant).

    usd-core >= 26 replaced UsdUtils.ComplianceChecker by the UsdValidation framework; older versions
    use the checker.
    """
    path = str(path)
    checker_class = getattr(UsdUtils, "ComplianceChecker", None)
    if checker_class is not None:
        checker = checker_class()
        checker.CheckCompliance(path)
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    from pxr import UsdValidation

    stage = Usd.Stage.Open(path)
    if stage is None:
        return [f"could not open {path}"]
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [
        f"{e.GetName()}: {e.GetMessage()}" for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error
    ]


def stage_summary(path: str | os.PathLike) -> str:
    """A few lines describing a stage file: units, time range, robots, bodies, shapes and metadata."""
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValueError(f"{path}: not a readable USD stage")
    prims = list(stage.Traverse())
    robots = [p for p in stage.GetDefaultPrim().GetChildren() if p.GetName().startswith("robot_")]
    bodies = [c for c in robots[0].GetChildren() if c.GetTypeName() == "Xform"] if robots else []
    kinds: dict[str, int] = {}
    for prim in prims:
        kinds[prim.GetTypeName()] = kinds.get(prim.GetTypeName(), 0) + 1
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    rate = stage.GetTimeCodesPerSecond()
    lines = [
        f"stage: {path}",
        f"upAxis {UsdGeom.GetStageUpAxis(stage)}, metersPerUnit {UsdGeom.GetStageMetersPerUnit(stage)}, "
        f"time codes {start:g}..{end:g} at {rate:g}/s ({(end - start + 1) / rate:.2f} s)",
        f"robots: {len(robots)}; bodies per robot: {len(bodies)} ({', '.join(b.GetName() for b in bodies)})",
        "prims: " + ", ".join(f"{n} {kinds[n]}" for n in sorted(kinds)),
        "customLayerData: " + ", ".join(f"{k}={v!r}" for k, v in sorted(stage.GetRootLayer().customLayerData.items())),
    ]
    failures = []  # the failure tasks: the first sample each robot's leg is failed in
    for robot in robots:
        for attribute in robot.GetAttributes():
            name = attribute.GetName()
            if name.startswith(f"{FAILED_ATTRIBUTE}:") and attribute.GetNumTimeSamples():
                first = next((t for t in attribute.GetTimeSamples() if attribute.Get(t)), None)
                if first is not None:
                    failures.append(f"{robot.GetName()} {name.rsplit(':', 1)[-1]} from time {first:g}")
    if failures:
        lines.append("failed legs: " + ", ".join(failures))
    return "\n".join(lines)
