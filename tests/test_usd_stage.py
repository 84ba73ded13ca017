import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from warp_quad.usd.stage import (
    CONTACT_COLOR,
    NO_CONTACT_COLOR,
    BoxShape,
    CapsuleShape,
    FootMarker,
    SphereShape,
    build_stage,
    save_stage,
    stage_summary,
    validation_errors,
    write_stage,
)

BODIES = ["base", "LF_SHANK", "RF_SHANK"]
FOOT = (0.08795, 0.01305, -0.31547)


def _random_quats(rng, shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _capture(horizon=12, robots=2, seed=0):
    rng = np.random.default_rng(seed)
    poses = np.zeros((horizon, robots, len(BODIES), 7), np.float32)
    poses[..., :3] = rng.normal(scale=0.5, size=poses[..., :3].shape)
    poses[..., 3:] = _random_quats(rng, poses.shape[:3])
    contact = rng.random((horizon, robots, 2)) > 0.5
    com_targets = rng.normal(size=(horizon, robots, 3)).astype(np.float32)
    shapes = [
        BoxShape("base_box", "base", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (1.049, 0.14, 0.18), (0.8, 0.45, 0.1)),
        CapsuleShape("base_capsule_left", "base", (-0.4345, 0.07, 0.0), (0.4345, 0.07, 0.0), 0.09),
        CapsuleShape("LF_SHANK_capsule", "LF_SHANK", (0.0, 0.013, 0.0), FOOT, 0.02),
        SphereShape("LF_FOOT", "LF_SHANK", FOOT, 0.03),
        SphereShape("RF_FOOT", "RF_SHANK", FOOT, 0.03),
    ]
    markers = [FootMarker("LF", "LF_SHANK", FOOT, 0.036), FootMarker("RF", "RF_SHANK", FOOT, 0.036)]
    kwargs = dict(
        body_names=BODIES,
        shapes=shapes,
        body_poses=poses,
        com_targets=com_targets,
        foot_contact=contact,
        foot_markers=markers,
        capture_rate=25.0,
        spacing=2.0,
        metadata={"task": "walk2", "method": "ours", "checkpoint": "runs/a/model_10.pt", "seed": 7},
    )
    return kwargs


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_stage_reads_back_units_time_range_poses_and_contact_colours(tmp_path, suffix):
    kwargs = _capture()
    path = write_stage(tmp_path / f"gait{suffix}", **kwargs)
    assert [p.name for p in tmp_path.iterdir()] == [f"gait{suffix}"]  # temp dir removed
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 11.0)
    assert stage.GetTimeCodesPerSecond() == 25.0
    data = stage.GetRootLayer().customLayerData
    assert (data["task"], data["method"], data["checkpoint"], data["seed"]) == (
        "walk2",
        "ours",
        "runs/a/model_10.pt",
        7,
    )
    poses, contact = kwargs["body_poses"], kwargs["foot_contact"]
    cache = UsdGeom.XformCache()
    for k in range(2):
        for b, name in enumerate(BODIES):
            prim = stage.GetPrimAtPath(f"/World/robot_{k}/{name}")
            xform = UsdGeom.Xformable(prim)
            translate_attr = prim.GetAttribute("xformOp:translate")
            assert translate_attr.GetNumTimeSamples() == 12
            for t in (0, 5, 11):
                local = xform.GetLocalTransformation(Usd.TimeCode(t))
                expected = Gf.Matrix4d().SetRotate(Gf.Quatd(float(poses[t, k, b, 6]), *map(float, poses[t, k, b, 3:6])))
                expected.SetTranslateOnly(Gf.Vec3d(*map(float, poses[t, k, b, :3])))
                assert np.allclose(np.array(local), np.array(expected), atol=1e-9)
                cache.SetTime(Usd.TimeCode(t))
                world = cache.GetLocalToWorldTransform(prim).ExtractTranslation()
                assert np.allclose(world, poses[t, k, b, :3] + np.array([0.0, 2.0 * k, 0.0]), atol=1e-6)
        for f, leg in enumerate(("LF", "RF")):
            colour = UsdGeom.Gprim(stage.GetPrimAtPath(f"/World/robot_{k}/{leg}_SHANK/{leg}_contact"))
            attr = colour.GetDisplayColorAttr()
            assert attr.GetNumTimeSamples() == 12
            for t in range(12):
                expected = CONTACT_COLOR if contact[t, k, f] else NO_CONTACT_COLOR
                assert tuple(attr.Get(Usd.TimeCode(t))[0]) == expected
        target = stage.GetPrimAtPath(f"/World/robot_{k}/com_target")
        assert tuple(target.GetAttribute("xformOp:translate").Get(Usd.TimeCode(3))) == pytest.approx(
            kwargs["com_targets"][3, k].tolist()
        )
    assert validation_errors(path) == []


def test_capsule_spans_its_segment_and_box_has_its_edge_lengths(tmp_path):
    stage = build_stage(**_capture(horizon=2, robots=1))
    capsule = UsdGeom.Capsule(stage.GetPrimAtPath("/World/robot_0/LF_SHANK/LF_SHANK_capsule"))
    assert capsule.GetAxisAttr().Get() == "Z" and capsule.GetRadiusAttr().Get() == pytest.approx(0.02)
    a, b = np.array([0.0, 0.013, 0.0]), np.array(FOOT)
    assert capsule.GetHeightAttr().Get() == pytest.approx(np.linalg.norm(b - a))
    local = capsule.GetLocalTransformation(Usd.TimeCode.Default())
    ends = [np.array(local.Transform(Gf.Vec3d(0, 0, s * capsule.GetHeightAttr().Get() / 2))) for s in (-1, 1)]
    assert np.allclose(ends[0], a, atol=1e-9) and np.allclose(ends[1], b, atol=1e-9)
    box = UsdGeom.Cube(stage.GetPrimAtPath("/World/robot_0/base/base_box"))
    corner = np.array(box.GetLocalTransformation(Usd.TimeCode.Default()).Transform(Gf.Vec3d(0.5, 0.5, 0.5)))
    assert np.allclose(corner, [0.5245, 0.07, 0.09])
    assert tuple(box.GetDisplayColorAttr().Get()[0]) == pytest.approx((0.8, 0.45, 0.1))


def test_validator_flags_a_stage_without_units(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Xform.Define(stage, "/World")
    bad = tmp_path / "bad.usda"
    stage.GetRootLayer().Export(str(bad))
    errors = validation_errors(bad)
    assert any("metersPerUnit" in e for e in errors) and any("upAxis" in e for e in errors)


def test_bad_input_is_named_and_leaves_no_file(tmp_path):
    kwargs = _capture()
    with pytest.raises(ValueError, match=r"body_poses: expected shape \[\*, \*, 3, 7\]"):
        build_stage(**dict(kwargs, body_poses=kwargs["body_poses"][..., :6]))
    poses = kwargs["body_poses"].copy()
    poses[2, 1, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"body_poses: non-finite value at index \[2, 1, 0, 0\]"):
        build_stage(**dict(kwargs, body_poses=poses))
    poses = kwargs["body_poses"].copy()
    poses[3, 1, 1, 3:] *= 2
    with pytest.raises(ValueError, match=r"quaternion of body 'LF_SHANK' \(sample 3, robot 1\) has norm 2.0"):
        build_stage(**dict(kwargs, body_poses=poses))
    with pytest.raises(ValueError, match=r"foot_contact: expected shape \[12, 2, 2\]"):
        build_stage(**dict(kwargs, foot_contact=kwargs["foot_contact"][:, :, :1]))
    with pytest.raises(ValueError, match=r"unknown body\(ies\) \['LH_SHANK'\]"):
        build_stage(**dict(kwargs, foot_markers=[FootMarker("LH", "LH_SHANK", FOOT, 0.03)] * 2))
    with pytest.raises(ValueError, match="unknown USD extension '.obj'"):
        save_stage(build_stage(**kwargs), tmp_path / "gait.obj")
    assert list(tmp_path.iterdir()) == []


def test_summary_names_robots_bodies_and_metadata(tmp_path):
    path = write_stage(tmp_path / "gait.usda", **_capture())
    summary = stage_summary(path)
    assert "upAxis Z, metersPerUnit 1.0, time codes 0..11 at 25/s (0.48 s)" in summary
    assert "robots: 2; bodies per robot: 3 (base, LF_SHANK, RF_SHANK)" in summary
    assert "task='walk2'" in summary


CYAN = (0.1, 0.75, 1.0)


def _shape_prims(stage, k):
    return {
        p.GetName(): p
        for p in Usd.PrimRange(stage.GetPrimAtPath(f"/World/robot_{k}"))
        if p.IsA(UsdGeom.Gprim) and not p.GetName().endswith("_contact")
    }


def test_a_failed_leg_is_tinted_and_flagged_from_its_failure_on(tmp_path):
    kwargs = _capture(horizon=8, robots=2)
    failed = np.zeros((8, 2, 2), bool)
    failed[3:, 0, 0] = True  # robot 0's LF fails at sample 3; its RF and robot 1's legs never
    stage = build_stage(
        **kwargs, failed_legs=failed, leg_bodies={"LF": ["LF_SHANK"], "RF": ["RF_SHANK"]}, failed_color=CYAN
    )
    shapes = _shape_prims(stage, 0)
    for name in ("LF_SHANK_capsule", "LF_FOOT"):
        attr = UsdGeom.Gprim(shapes[name]).GetDisplayColorAttr()
        normal = tuple(attr.Get(Usd.TimeCode.Default())[0])
        assert attr.GetNumTimeSamples() == 8 and normal != pytest.approx(CYAN)
        for t in range(8):
            assert tuple(attr.Get(Usd.TimeCode(t))[0]) == pytest.approx(CYAN if t >= 3 else normal), (name, t)
    for k in (0, 1):
        for name, prim in _shape_prims(stage, k).items():
            if k == 1 or not name.startswith("LF_"):
                assert UsdGeom.Gprim(prim).GetDisplayColorAttr().GetNumTimeSamples() == 0, (k, name)
    lf = stage.GetPrimAtPath("/World/robot_0").GetAttribute("warp_quad:failed:LF")
    assert [lf.Get(Usd.TimeCode(t)) for t in range(8)] == [t >= 3 for t in range(8)]
    for k, leg in ((0, "RF"), (1, "LF"), (1, "RF")):
        attr = stage.GetPrimAtPath(f"/World/robot_{k}").GetAttribute(f"warp_quad:failed:{leg}")
        assert attr.IsValid() and attr.Get() is False and attr.GetNumTimeSamples() == 0, (k, leg)
    path = save_stage(stage, tmp_path / "failed.usda")
    assert "failed legs: robot_0 LF from time 3" in stage_summary(path) and validation_errors(path) == []
    # no leg ever failing: the flags exist, unsampled, and no shape colour is sampled
    quiet = build_stage(
        **kwargs,
        failed_legs=np.zeros_like(failed),
        leg_bodies={"LF": ["LF_SHANK"], "RF": ["RF_SHANK"]},
        failed_color=CYAN,
    )
    assert all(
        a.GetNumTimeSamples() == 0
        for p in quiet.Traverse()
        for a in p.GetAttributes()
        if a.GetName().startswith("warp_quad:")
        or (a.GetName() == "primvars:displayColor" and "_contact" not in p.GetName())
    )
    assert quiet.GetPrimAtPath("/World/robot_1").GetAttribute("warp_quad:failed:RF").Get() is False
    assert "failed legs" not in stage_summary(save_stage(quiet, tmp_path / "quiet.usda"))


def test_failed_legs_input_is_checked():
    kwargs = _capture(horizon=4, robots=2)
    failed = np.zeros((4, 2, 2), bool)
    legs = {"LF": ["LF_SHANK"], "RF": ["RF_SHANK"]}
    with pytest.raises(ValueError, match="failed_legs: needs leg_bodies"):
        build_stage(**kwargs, failed_legs=failed, failed_color=CYAN)
    with pytest.raises(ValueError, match=r"failed_legs: expected shape \[4, 2, 2\]"):
        build_stage(**kwargs, failed_legs=failed[:, :, :1], leg_bodies=legs, failed_color=CYAN)
    with pytest.raises(ValueError, match="failed_color: expected an RGB triple"):
        build_stage(**kwargs, failed_legs=failed, leg_bodies=legs)
    with pytest.raises(ValueError, match=r"unknown body\(ies\) \['LH_SHANK'\]"):
        build_stage(
            **kwargs, failed_legs=failed, leg_bodies={"LF": ["LF_SHANK"], "LH": ["LH_SHANK"]}, failed_color=CYAN
        )
