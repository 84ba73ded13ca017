"""evaluate and export_usd on the real environment, tiny CPU settings (2 worlds, well under a second of sim)."""

import json

import numpy as np
import pytest
import warp as wp
from pxr import Gf, Usd, UsdGeom

from warp_quad import evaluate as evaluate_cli
from warp_quad import export_usd
from warp_quad.eval.record import validate_record
from warp_quad.eval.rollout import load_policy, make_eval_env, scripted_policy
from warp_quad.learn.config import for_device, update_from_dict
from warp_quad.usd import capture as usd_capture
from warp_quad.usd.stage import CONTACT_COLOR, NO_CONTACT_COLOR, validation_errors, write_stage

EPISODE_SECONDS = "0.2"  # 10 control steps at 50 Hz


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """An untrained mappo checkpoint written by the learner's own Runner (the format evaluate must read)."""
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    run_dir = tmp_path_factory.mktemp("run")
    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk4"}, "num_envs": 2, "seed": 3},
            "run": {"method": "mappo", "run_dir": str(run_dir), "progress": False},
        },
    )
    runner = Runner(make_env(cfg), cfg, run_dir=run_dir)
    return runner.save(run_dir / "checkpoints" / "iter_000000.pt")


def test_evaluate_cli_writes_a_valid_record_and_prints_its_row(checkpoint, tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = evaluate_cli.main(
        [
            "--checkpoint",
            str(checkpoint),
            "--episodes",
            "3",
            "--batch-size",
            "2",
            "--episode-seconds",
            EPISODE_SECONDS,
            "--device",
            "cpu",
            "--seed",
            "5",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    record = validate_record(json.loads(out.read_text()), str(out))
    assert (record["task"], record["method"], record["seed"], record["episodes"]) == ("walk4", "mappo", 5, 3)
    assert record["checkpoint"] == str(checkpoint) and record["device"] == "cpu"
    assert record["max_episode_length"] == 10 and record["control_dt"] == pytest.approx(0.02)
    assert record["success"]["count"] + record["falls"] == 3
    assert 0 < record["episode_length"]["mean"] <= 10
    assert record["rmp_choice"] is None  # mappo has no RMP choice
    assert record["extra"]["train_seed"] == 3 and record["extra"]["episode_seconds_override"] is True
    printed = capsys.readouterr().out
    assert "| walk4 | mappo | 3 | 5 | 3 |" in printed and str(out) in printed  # train seed 3, eval seed 5


def test_batched_evaluation_equals_one_batch_without_randomization():
    # Identical worlds (no randomisation, zero actions): batching must not change any number.
    policy = scripted_policy("zero", "walk4", "cpu")
    kwargs = dict(episodes=3, device="cpu", seed=0, randomize=False, episode_seconds=float(EPISODE_SECONDS))
    batched = evaluate_cli.evaluate(policy, batch_size=2, **kwargs)
    single = evaluate_cli.evaluate(policy, batch_size=3, **kwargs)
    assert batched["com_abs_dev"]["mean"] == pytest.approx(single["com_abs_dev"]["mean"], abs=1e-6)
    assert batched["com_abs_dev"]["std"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    assert batched["success"] == single["success"] and batched["episodes"] == 3
    assert batched["com_abs_dev"]["mean"][2] > 0  # the COM is not exactly on its target


@pytest.mark.parametrize("cli", ["evaluate", "export_usd"])
def test_missing_or_corrupt_checkpoint_gives_a_clear_error_and_no_output(cli, tmp_path, capsys):
    main = {"evaluate": evaluate_cli.main, "export_usd": export_usd.main}[cli]
    out = tmp_path / ("eval.json" if cli == "evaluate" else "gait.usda")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"PK\x03\x04 this is not a torch checkpoint")
    for path, message in ((tmp_path / "missing.pt", "does not exist"), (corrupt, "corrupt")):
        assert main(["--checkpoint", str(path), "--device", "cpu", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err and str(path) in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.pt"]


def test_export_rejects_unknown_extension_before_simulating(tmp_path, capsys):
    assert export_usd.main(["--policy", "zero", "--device", "cpu", "--out", str(tmp_path / "gait.obj")]) == 2
    assert "unknown USD extension '.obj'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_exported_stage_matches_the_simulated_poses_contacts_and_asset(checkpoint, tmp_path):
    policy = load_policy(checkpoint, "cpu")
    env = make_eval_env(policy, num_envs=2, device="cpu", seed=1, randomize=True)
    body_names, shapes, markers = usd_capture.robot_geometry(env)
    captured = usd_capture.capture(env, policy.make_act(env), samples=6)
    path = write_stage(
        tmp_path / "gait.usdc",
        body_names=body_names,
        shapes=shapes,
        body_poses=captured["body_poses"],
        com_targets=captured["com_targets"],
        foot_contact=captured["foot_contact"],
        foot_markers=markers,
        capture_rate=1.0 / env.control_dt,
        metadata={"task": "walk4"},
        spacing=1.5,
    )
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, 5, 50)
    # The last time code against the simulator's state, read independently of the capture.
    body_q = wp.to_torch(env.state_0.body_q).view(2, -1, 7).numpy()
    contact = env.info["foot_contact"].numpy() > 0.5
    last = Usd.TimeCode(5)
    for k in range(2):
        for b, name in enumerate(body_names):
            prim = stage.GetPrimAtPath(f"/World/robot_{k}/{name}")
            assert prim.GetAttribute("xformOp:translate").GetNumTimeSamples() == 6
            local = UsdGeom.Xformable(prim).GetLocalTransformation(last)
            x, y, z, w = body_q[k, b, 3:].tolist()
            expected = Gf.Matrix4d().SetRotate(Gf.Quatd(w, x, y, z))
            expected.SetTranslateOnly(Gf.Vec3d(*body_q[k, b, :3].tolist()))
            assert np.allclose(np.array(local), np.array(expected), atol=1e-6)
        for f, leg in enumerate(("LF", "RF", "LH", "RH")):
            gprim = UsdGeom.Gprim(stage.GetPrimAtPath(f"/World/robot_{k}/{leg}_SHANK/{leg}_contact"))
            assert tuple(gprim.GetDisplayColorAttr().Get(last)[0]) == (
                CONTACT_COLOR if contact[k, f] else NO_CONTACT_COLOR
            )
    # Collision geometry equals the asset's (robot.py's leg geometry, read from the Newton model).
    shank = UsdGeom.Capsule(stage.GetPrimAtPath("/World/robot_0/LF_SHANK/LF_SHANK_capsule"))
    half = shank.GetHeightAttr().Get() / 2
    ends = [
        np.array(shank.GetLocalTransformation(Usd.TimeCode.Default()).Transform(Gf.Vec3d(0, 0, s * half)))
        for s in (-1, 1)
    ]
    a, b = env.geometry.shank_a[0], env.geometry.shank_b[0]
    assert (np.allclose(ends[0], a, atol=1e-6) and np.allclose(ends[1], b, atol=1e-6)) or (
        np.allclose(ends[0], b, atol=1e-6) and np.allclose(ends[1], a, atol=1e-6)
    )
    assert shank.GetRadiusAttr().Get() == pytest.approx(float(env.geometry.shank_radius[0]))
    box = UsdGeom.Cube(stage.GetPrimAtPath("/World/robot_0/base/base_box"))
    corner = box.GetLocalTransformation(Usd.TimeCode.Default()).Transform(Gf.Vec3d(0.5, 0.5, 0.5))
    assert np.allclose(np.abs(np.array(corner)), [0.5245, 0.07, 0.09], atol=1e-6)
    # COM target marker sits at COM - com_error: its height is the task's target height.
    target = stage.GetPrimAtPath("/World/robot_0/com_target").GetAttribute("xformOp:translate").Get(last)
    assert target[2] == pytest.approx(env.task.target_height, abs=1e-4)


def test_export_cli_scripted_policy_writes_usdz_with_metadata(tmp_path, capsys):
    out = tmp_path / "asset.usdz"
    assert (
        export_usd.main(
            [
                "--policy",
                "random",
                "--task",
                "walk2",
                "--envs",
                "2",
                "--seconds",
                "0.1",
                "--device",
                "cpu",
                "--seed",
                "4",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert [p.name for p in tmp_path.iterdir()] == ["asset.usdz"]
    stage = Usd.Stage.Open(str(out))
    data = stage.GetRootLayer().customLayerData
    assert (data["task"], data["method"], data["checkpoint"], data["seed"]) == ("walk2", "random", "", 4)
    assert stage.GetEndTimeCode() == 4 and stage.GetPrimAtPath("/World/robot_1/base").IsValid()
    printed = capsys.readouterr().out
    assert "robots: 2; bodies per robot: 13" in printed and printed.strip().splitlines()[-1] == f"written {out}"


def test_ours_records_rmp_choices_and_repeats_exactly_with_the_same_seed(tmp_path):
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk3"}, "num_envs": 2, "seed": 0},
            "run": {"method": "ours", "run_dir": str(tmp_path), "progress": False},
        },
    )
    path = Runner(make_env(cfg), cfg, run_dir=tmp_path).save(tmp_path / "ours.pt")
    policy = load_policy(path, "cpu")
    kwargs = dict(episodes=2, device="cpu", seed=2, randomize=True, episode_seconds=float(EPISODE_SECONDS))
    first, second = evaluate_cli.evaluate(policy, **kwargs), evaluate_cli.evaluate(policy, **kwargs)
    choice = first["rmp_choice"]
    assert choice["names"] == ["target", "collision"] and sorted(choice["per_leg"]) == ["LF", "LH", "RF", "RH"]
    steps = 2 * first["episode_length"]["mean"]  # alive steps over both episodes
    for fractions in choice["per_leg"].values():
        assert sum(fractions) == pytest.approx(1.0)
        assert all(abs(f * steps - round(f * steps)) < 1e-6 for f in fractions)  # counts of alive steps
    assert first["com_abs_dev"] == second["com_abs_dev"] and first["rmp_choice"] == second["rmp_choice"]
    # walk3 penalises LF; an untrained policy stands on all feet at first, so LF is down on some steps
    contact = first["leg_contact"]
    assert contact["penalised_legs"] == ["LF"] and contact["penalised_any"] == contact["per_leg"]["LF"] > 0.0


def test_evaluation_ends_episodes_by_falls_only_even_for_a_policy_trained_with_contact_terminations(tmp_path):
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {
                "task": {"name": "walk1", "end_on_penalised_contact": True, "end_on_thigh_contact": True},
                "num_envs": 2,
                "seed": 0,
            },
            "run": {"method": "ours", "run_dir": str(tmp_path), "progress": False},
        },
    )
    train_env = make_env(cfg)
    assert train_env.task.end_on_penalised_contact and train_env.task.end_on_thigh_contact
    path = Runner(train_env, cfg, run_dir=tmp_path).save(tmp_path / "walk1_endcontact.pt")
    policy = load_policy(path, "cpu")
    env = make_eval_env(policy, num_envs=2, device="cpu", seed=0, randomize=False)
    assert not env.task.end_on_penalised_contact and not env.task.end_on_thigh_contact
    assert env.task.penalised_legs == ("LF", "RF", "RH")


def test_evaluation_records_the_rmp_the_env_applied_under_a_choice_override(tmp_path):
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk4"}, "num_envs": 2, "seed": 0, "action": {"choice": "collision"}},
            "run": {"method": "ours", "run_dir": str(tmp_path), "progress": False},
        },
    )
    path = Runner(make_env(cfg), cfg, run_dir=tmp_path).save(tmp_path / "ours_collision.pt")
    record = evaluate_cli.evaluate(
        load_policy(path, "cpu"),
        episodes=2,
        device="cpu",
        seed=0,
        randomize=False,
        episode_seconds=float(EPISODE_SECONDS),
    )
    assert record["rmp_choice"]["overall"] == [0.0, 1.0]  # the untrained policy picks both; the env ran collision
    assert record["leg_contact"]["penalised_legs"] == [] and record["leg_contact"]["penalised_any"] is None


def test_batched_evaluation_equals_one_batch_with_randomization():
    # Randomisation is keyed by the global world index: batches of 2 see the worlds one batch of 3 sees.
    policy = scripted_policy("zero", "walk4", "cpu")
    kwargs = dict(episodes=3, device="cpu", seed=4, randomize=True, episode_seconds=float(EPISODE_SECONDS))
    batched = evaluate_cli.evaluate(policy, batch_size=2, **kwargs)
    single = evaluate_cli.evaluate(policy, batch_size=3, **kwargs)
    assert batched["com_abs_dev"]["std"][0] > 1e-4  # the worlds do differ
    assert batched["com_abs_dev"]["mean"] == pytest.approx(single["com_abs_dev"]["mean"], abs=1e-5)
    assert batched["com_abs_dev"]["std"] == pytest.approx(single["com_abs_dev"]["std"], abs=1e-5)


def _leg_shapes(stage, k, leg):
    """robot k's shapes on the leg's hip, thigh and shank (the contact marker is no shape)."""
    prims = [stage.GetPrimAtPath(f"/World/robot_{k}/{leg}_{part}") for part in ("HIP", "THIGH", "SHANK")]
    return [c for body in prims for c in body.GetChildren() if c.IsA(UsdGeom.Gprim) and c.GetName() != f"{leg}_contact"]


def test_a_fail1_lift_export_tints_the_failed_leg_cyan_from_its_failure_on(tmp_path, monkeypatch):
    import dataclasses

    from warp_quad.render.renderer import FAILED_LEG_RGBA
    from warp_quad.utils.config import apply_overrides

    envs = []

    def keep_env(*args, **kwargs):
        envs.append(make_eval_env(*args, **kwargs))
        return envs[-1]

    monkeypatch.setattr(usd_capture, "make_eval_env", keep_env)
    policy = scripted_policy("zero", "fail1-lift", "cpu", seed=0)
    early = {"task": {"failure_window": [0.1, 0.1]}}  # control step 5 of each world's first episode
    policy = dataclasses.replace(policy, env_config=apply_overrides(policy.env_config, early))
    path = usd_capture.capture_stage(
        policy, tmp_path / "fail.usda", device="cpu", seconds=0.2, envs=3, seed=0, randomize=False, spacing=2.0
    )
    stage = Usd.Stage.Open(str(path))
    assert stage.GetRootLayer().customLayerData["episode_resets"] == 0 and stage.GetEndTimeCode() == 9
    steps, legs = envs[0].views.failure_step.numpy(), envs[0].views.failure_legs.numpy() > 0.5  # the schedule
    assert steps.tolist() == [5, 5, 5] and legs.sum(axis=1).tolist() == [1, 1, 1]
    assert len({int(np.argmax(row)) for row in legs}) > 1  # the robots lose different legs: no mixing them up
    cyan = pytest.approx(FAILED_LEG_RGBA[:3])
    for k in range(3):
        robot = stage.GetPrimAtPath(f"/World/robot_{k}")
        for j, leg in enumerate(("LF", "RF", "LH", "RH")):
            flag = robot.GetAttribute(f"warp_quad:failed:{leg}")
            assert [flag.Get(Usd.TimeCode(t)) for t in range(10)] == [bool(legs[k, j]) and t >= 5 for t in range(10)]
            shapes = _leg_shapes(stage, k, leg)
            assert len(shapes) >= 3, (k, leg)  # thigh and shank capsules, foot sphere
            for prim in shapes:
                attr = UsdGeom.Gprim(prim).GetDisplayColorAttr()
                normal = tuple(attr.Get(Usd.TimeCode.Default())[0])
                assert normal != cyan
                for t in range(10):  # normal before the failure's step, cyan from it on (play's frames)
                    expected = cyan if legs[k, j] and t >= 5 else pytest.approx(normal)
                    assert tuple(attr.Get(Usd.TimeCode(t))[0]) == expected, (k, leg, prim.GetName(), t)
                assert attr.GetNumTimeSamples() == (10 if legs[k, j] else 0)
            marker = UsdGeom.Gprim(stage.GetPrimAtPath(f"/World/robot_{k}/{leg}_SHANK/{leg}_contact"))
            assert tuple(marker.GetDisplayColorAttr().Get(Usd.TimeCode(7))[0]) in (CONTACT_COLOR, NO_CONTACT_COLOR)
        for prim in stage.GetPrimAtPath(f"/World/robot_{k}/base").GetChildren():
            assert UsdGeom.Gprim(prim).GetDisplayColorAttr().GetNumTimeSamples() == 0  # the trunk keeps its colour
    assert validation_errors(path) == []


def test_a_walk4_export_writes_no_failure_samples(tmp_path, capsys):
    out = tmp_path / "walk4.usda"
    argv = ["--policy", "zero", "--task", "walk4", "--envs", "2", "--seconds", "0.1", "--device", "cpu"]
    assert export_usd.main([*argv, "--out", str(out)]) == 0
    assert "failed legs" not in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    prims = list(stage.Traverse())
    assert not [a.GetPath() for p in prims for a in p.GetAttributes() if a.GetName().startswith("warp_quad:")]
    sampled = [
        p.GetPath()
        for p in prims
        if p.IsA(UsdGeom.Gprim) and not p.GetName().endswith("_contact") and p.GetName() != "com_target"
        if UsdGeom.Gprim(p).GetDisplayColorAttr().GetNumTimeSamples()
    ]
    assert sampled == [] and len(prims) > 50


def test_sampled_action_evaluation_is_seeded_recorded_apart_and_differs_from_the_mode(tmp_path, capsys):
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    run_dir = tmp_path / "run"
    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk4"}, "num_envs": 2, "seed": 0},
            "run": {"method": "ours", "run_dir": str(run_dir), "progress": False},
        },
    )
    path = Runner(make_env(cfg), cfg, run_dir=run_dir).save(run_dir / "checkpoints" / "iter_000000.pt")
    common = ["--checkpoint", str(path), "--episodes", "2", "--episode-seconds", EPISODE_SECONDS]
    common += ["--device", "cpu", "--no-progress"]

    assert evaluate_cli.main(common + ["--seed", "1", "--sample-actions", "both"]) == 0
    default = run_dir / "eval" / "iter_000000_seed1_sampled-both.json"  # beside, never over, the deterministic JSON
    first = validate_record(json.loads(default.read_text()), str(default))
    assert first["extra"]["action_sampling"] == "both"
    again = tmp_path / "again.json"
    mode = tmp_path / "deterministic" / "mode.json"
    other_seed = tmp_path / "other.json"
    assert evaluate_cli.main(common + ["--seed", "1", "--sample-actions", "both", "--out", str(again)]) == 0
    assert evaluate_cli.main(common + ["--seed", "1", "--out", str(mode)]) == 0
    assert evaluate_cli.main(common + ["--seed", "2", "--sample-actions", "both", "--out", str(other_seed)]) == 0
    again, mode, other_seed = (json.loads(p.read_text()) for p in (again, mode, other_seed))
    assert again["com_abs_dev"] == first["com_abs_dev"] and again["rmp_choice"] == first["rmp_choice"]
    assert "action_sampling" not in mode["extra"]
    assert mode["com_abs_dev"] != first["com_abs_dev"]  # the noise reaches the joints
    assert mode["rmp_choice"] != first["rmp_choice"]  # and the RMP choice
    assert other_seed["com_abs_dev"] != first["com_abs_dev"]

    # the report lists sampled evaluations apart from Table 1; the same evaluation seed is no duplicate there
    from warp_quad.eval.report import report_outputs

    outputs = report_outputs([run_dir / "eval", tmp_path / "deterministic"])
    assert "| walk4 | ours |" in outputs["table1.md"]
    assert outputs["table1.md"].count("| walk4 | ours |") == 1  # the deterministic evaluation only
    sampled = outputs["sampled_actions.md"]
    assert sampled.count("| both | walk4 | ours |") == 1


def test_sample_actions_needs_a_training_checkpoint(checkpoint, tmp_path, capsys):
    from warp_quad import export_policy

    base = ["--episodes", "1", "--episode-seconds", EPISODE_SECONDS, "--device", "cpu", "--sample-actions", "both"]
    for policy in (["--policy", "zero"], ["--policy", "mpc"]):
        assert evaluate_cli.main(base + policy + ["--out", str(tmp_path / "x.json")]) == 2
        assert "--sample-actions needs --checkpoint" in capsys.readouterr().err
    exported = tmp_path / "policy.pt"
    assert export_policy.main(["--checkpoint", str(checkpoint), "--out", str(exported)]) == 0
    capsys.readouterr()
    assert evaluate_cli.main(base + ["--checkpoint", str(exported), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "exported policy" in err and "needs a training checkpoint" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
