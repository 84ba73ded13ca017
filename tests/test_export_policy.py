"""export_policy: the exported actor equals act_inference, carries its metadata, and evaluates like its checkpoint."""

import json

import numpy as np
import pytest
import torch

from warp_quad import evaluate as evaluate_cli
from warp_quad import export_policy
from warp_quad.env.config import LEGS
from warp_quad.export.load import is_torchscript_policy, load_torchscript_policy
from warp_quad.kernels.env.observations import OBS_DIM, STATE_DIM
from warp_quad.learn.checkpoint import policy_from_checkpoint
from warp_quad.learn.config import for_device, update_from_dict

METHODS = ("ours", "mappo", "ppo")


def _untrained_but_nontrivial_checkpoint(run_dir, method):
    """A Runner checkpoint whose normaliser statistics and head weights are far from their initial values,
    so that a lost normaliser or a wrong head would change the outputs."""
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk4"}, "num_envs": 2, "seed": 1},
            "run": {"method": method, "run_dir": str(run_dir), "progress": False},
        },
    )
    runner = Runner(make_env(cfg), cfg, run_dir=run_dir)
    policy = runner.policy
    generator = torch.Generator().manual_seed(0)
    obs_width = runner.view.obs_dim
    policy.obs_normalizer.update(torch.randn(64, 4, obs_width, generator=generator) * 2.0 + 0.5)
    with torch.no_grad():
        for head in (policy.actor.mean_head, policy.actor.choice_head):
            if head is not None:
                head.weight.mul_(100.0)
    return runner.save(run_dir / "checkpoints" / f"{method}.pt")


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    return {method: _untrained_but_nontrivial_checkpoint(run_dir, method) for method in METHODS}


def _reference(checkpoint, obs):
    policy, view, _config = policy_from_checkpoint(checkpoint)
    actor_obs = obs.unsqueeze(1) if view.method == "ppo" else obs
    choice, offsets = policy.act_inference(actor_obs)
    return choice, offsets.reshape(obs.shape[0], 4, 3)


def _random_input(method, batch=64):
    shape = (batch, STATE_DIM) if method == "ppo" else (batch, len(LEGS), OBS_DIM)
    return torch.randn(shape, generator=torch.Generator().manual_seed(7)) * 3.0


@pytest.mark.parametrize("method", METHODS)
def test_torchscript_export_equals_act_inference(method, checkpoints, tmp_path):
    out = tmp_path / f"{method}.pt"
    assert (
        export_policy.main(["--checkpoint", str(checkpoints[method]), "--format", "torchscript", "--out", str(out)])
        == 0
    )
    module, metadata = load_torchscript_policy(out)
    obs = _random_input(method)
    choice, offsets = _reference(checkpoints[method], obs)
    outputs = module(obs)
    if method == "ours":
        exported_choice, exported_offsets = outputs
        assert torch.equal(exported_choice, choice)
        assert 0 < int(choice.sum()) < choice.numel()  # both RMPs are chosen somewhere: argmax is really tested
    else:
        exported_offsets = outputs
    assert exported_offsets.shape == (64, 4, 3)
    assert torch.allclose(exported_offsets, offsets, atol=1e-5, rtol=0)
    assert offsets.abs().max() > 0.1  # the amplified heads give offsets well above the tolerance


def test_metadata_states_layout_action_scale_and_run(checkpoints, tmp_path):
    out = tmp_path / "ours.pt"
    export_policy.main(["--checkpoint", str(checkpoints["ours"]), "--out", str(out)])  # format from the extension
    assert is_torchscript_policy(out) and not is_torchscript_policy(checkpoints["ours"])
    _module, metadata = load_torchscript_policy(out)
    assert metadata["input"]["name"] == "obs" and metadata["input"]["shape"] == ["batch", 4, OBS_DIM]
    fields = metadata["input"]["fields"]
    assert sum(f["width"] for f in fields) == OBS_DIM and fields[-1]["offset"] + fields[-1]["width"] == OBS_DIM
    assert {"joint_pos", "leg_id", "phase"} <= {f["name"] for f in fields}
    assert [o["name"] for o in metadata["outputs"]] == ["rmp_choice", "joint_offsets"]
    assert metadata["outputs"][0]["values"] == ["target", "collision"]
    assert (
        metadata["action_scale"] == 0.5
        and metadata["stiffness"] == 85.0
        and metadata["control_dt"] == pytest.approx(0.02)
    )
    assert metadata["legs"] == list(LEGS) and len(metadata["joints"]) == 12
    assert np.asarray(metadata["default_joint_q"]).shape == (4, 3)
    assert (metadata["task"], metadata["method"], metadata["train_config"]["env"]["seed"]) == ("walk4", "ours", 1)


@pytest.mark.parametrize("method", ["ours", "ppo"])
def test_onnx_export_equals_act_inference(method, checkpoints, tmp_path):
    onnxruntime = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    out = tmp_path / f"{method}.onnx"
    assert export_policy.main(["--checkpoint", str(checkpoints[method]), "--format", "onnx", "--out", str(out)]) == 0
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    metadata = json.loads(session.get_modelmeta().custom_metadata_map["warp_quad"])
    assert [i.name for i in session.get_inputs()] == [metadata["input"]["name"]]
    obs = _random_input(method, batch=33)  # a batch size other than the export example's
    outputs = dict(
        zip([o.name for o in session.get_outputs()], session.run(None, {metadata["input"]["name"]: obs.numpy()}))
    )
    choice, offsets = _reference(checkpoints[method], obs)
    np.testing.assert_allclose(outputs["joint_offsets"], offsets.numpy(), atol=1e-5, rtol=0)
    if method == "ours":
        np.testing.assert_array_equal(outputs["rmp_choice"], choice.numpy())
    assert metadata["action_scale"] == 0.5


def test_evaluate_runs_an_exported_policy_with_the_checkpoints_metrics(checkpoints, tmp_path):
    exported = tmp_path / "ours_policy.pt"
    assert export_policy.main(["--checkpoint", str(checkpoints["ours"]), "--out", str(exported)]) == 0
    records = {}
    for name, source in (("checkpoint", checkpoints["ours"]), ("exported", exported)):
        out = tmp_path / f"{name}.json"
        assert (
            evaluate_cli.main(
                [
                    "--checkpoint",
                    str(source),
                    "--episodes",
                    "3",
                    "--episode-seconds",
                    "0.3",
                    "--device",
                    "cpu",
                    "--seed",
                    "2",
                    "--out",
                    str(out),
                    "--no-progress",
                ]
            )
            == 0
        )
        records[name] = json.loads(out.read_text())
    a, b = records["checkpoint"], records["exported"]
    assert (b["task"], b["method"], b["checkpoint"]) == ("walk4", "ours", str(exported))
    np.testing.assert_allclose(b["com_abs_dev"]["mean"], a["com_abs_dev"]["mean"], atol=1e-5)
    assert b["success"] == a["success"] and b["episode_length"] == a["episode_length"]
    np.testing.assert_allclose(b["rmp_choice"]["overall"], a["rmp_choice"]["overall"], atol=1e-9)


def test_bad_arguments_exit_2_and_write_nothing(checkpoints, tmp_path, capsys):
    assert export_policy.main(["--checkpoint", str(checkpoints["ours"]), "--out", str(tmp_path / "policy.bin")]) == 2
    assert "cannot tell the format" in capsys.readouterr().err
    assert export_policy.main(["--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "p.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
