"""where a control step's time goes: RMP, PD, physics, measurements, policy inference, PPO update

One training setup (the device defaults of `warp_quad.learn.config.for_device`, method and task as given) is
built and trained for two iterations (kernel compilation, warm-up), then a control step is taken apart: the env's
own phase list (`QuadrupedEnv.control_step_phases`, the same calls the captured step makes, in the same order) is
run uncaptured, phase by phase, with the device synchronised before and after each (torch and Warp streams), and
timed with perf_counter; the policy's inference (actor and critic, sampling) is timed the same way. The PPO update
is one iteration's `update_time`, spread over its `num_steps_per_env` control steps. Beside the sum of the phases
the captured (graph) env step is timed on its own: the difference is launch overhead the graph removes.
Outside the normal path: nothing here runs in training.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch
import warp as wp

from warp_quad.utils.cli_args import add_device_argument, add_output_argument

PHASE_ORDER = (
    "policy inference",
    "rmp",
    "joint targets",
    "pd",
    "physics",
    "measurements",
    "rewards",
    "observations",
    "resets",
    "ppo update",
)


def _synchronizer(device: str):
    wp_device = wp.get_device(device)

    def sync():
        wp.synchronize_device(wp_device)
        if wp_device.is_cuda:
            torch.cuda.synchronize(torch.device(device))

    return sync


def profile_control_step(method: str, device: str, num_envs: int, steps: int, task: str = "walk4") -> dict:
    from warp_quad.bench.train import bench_runner

    sync = _synchronizer(device)
    with tempfile.TemporaryDirectory(prefix="wq_bench_profile_") as run_dir:
        runner = bench_runner(method, device, num_envs, 3, task, run_dir)
        cfg, env = runner.cfg, runner.env
        rows = [runner.iterate() for _ in range(2)]  # compile, capture, warm the allocator
        update_per_step = rows[-1]["update_time"] / cfg.learner.num_steps_per_env

        policy, view = runner.policy, runner.view
        seconds: dict[str, float] = {}

        def timed(name, fn):
            sync()
            start = time.perf_counter()
            out = fn()
            sync()
            seconds[name] = seconds.get(name, 0.0) + time.perf_counter() - start
            return out

        def infer():
            with torch.no_grad():
                obs, state = runner.obs, runner.state
                dist = policy.actor(policy.actor_input(view.actor_obs(obs, state)))
                policy.values(policy.critic_input(state))
                choice, u = dist.sample()
                return choice, dist.env_action(u)

        phases = env.control_step_phases()
        for _ in range(steps):
            choice, continuous = timed("policy inference", infer)
            actions = view.env_actions(choice, continuous)
            env.load_actions(actions)
            with env.ordered_with_torch():
                for name, fn in phases:
                    timed(name, fn)
        # the captured step as training runs it, for the launch overhead the graph saves
        actions = view.env_actions(*infer())
        env.step(actions)
        sync()
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        sync()
        step_captured = (time.perf_counter() - start) / steps
        graph = env.graph_captured

    ms = {name: 1e3 * s / steps for name, s in seconds.items()}
    ms["ppo update"] = 1e3 * update_per_step
    total = sum(ms.values())
    env_phases = sum(v for k, v in ms.items() if k not in ("policy inference", "ppo update"))
    return {
        "method": method,
        "task": task,
        "num_envs": num_envs,
        "steps": steps,
        "ms_per_control_step": {k: ms[k] for k in PHASE_ORDER if k in ms},
        "share": {k: ms[k] / total for k in PHASE_ORDER if k in ms},
        "env_phases_uncaptured_ms": env_phases,
        "env_step_as_trained_ms": 1e3 * step_captured,
        "env_step_graph": graph,
        "training_samples_per_s_estimate": num_envs / (1e-3 * (total - env_phases) + step_captured),
    }


def format_table(result: dict) -> str:
    lines = ["| phase | ms per control step | share |", "|---|---|---|"]
    for name, value in result["ms_per_control_step"].items():
        lines.append(f"| {name} | {value:.3f} | {result['share'][name]:.1%} |")
    lines.append(
        f"| env step as trained ({'graph' if result['env_step_graph'] else 'no graph'}) | "
        f"{result['env_step_as_trained_ms']:.3f} | vs {result['env_phases_uncaptured_ms']:.3f} uncaptured |"
    )
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_device_argument(parser, "cpu or cuda:N", default="cpu")
    parser.add_argument("--num-envs", type=int, default=64, help="worlds")
    parser.add_argument("--steps", type=int, default=20, help="profiled control steps")
    parser.add_argument("--method", default="ours", choices=("ours", "mappo", "ppo"))
    parser.add_argument("--task", default="walk4", choices=("walk4", "walk3", "walk2", "walk1"))
    add_output_argument(parser, "JSON output path (default runs/bench/profile_<device>.json)")


def main(args: argparse.Namespace) -> int:
    from warp_quad.bench.records import record_header, record_path
    from warp_quad.utils.atomic_io import write_json_atomic
    from warp_quad.utils.config import ConfigError
    from warp_quad.utils.devices import check_device
    from warp_quad.utils.provenance import device_name

    try:
        device = check_device(args.device)
    except ConfigError as err:
        raise SystemExit(f"bench profile: {err}") from None
    if args.num_envs < 1 or args.steps < 1:
        raise SystemExit("bench profile: --num-envs and --steps must be positive")
    wp.config.log_level = wp.LOG_WARNING
    print(
        f"control-step profile on {device} ({device_name(device)}): {args.method}, {args.task}, {args.num_envs} worlds"
    )
    result = profile_control_step(args.method, device, args.num_envs, args.steps, task=args.task)
    print(format_table(result), flush=True)
    info = {
        **record_header(device),
        "timing": "perf_counter between device synchronisations (torch and Warp)",
    }
    out = record_path(args.out, "profile", device)
    write_json_atomic(out, {**info, "results": [result]})
    print(f"wrote {out}")
    return 0
