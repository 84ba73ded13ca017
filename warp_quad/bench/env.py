"""env-steps/s of our environment and of a bare Newton SolverMuJoCo loop, side by side

Environment throughput: env-steps/s of QuadrupedEnv and of a bare Newton SolverMuJoCo loop on the same asset.

The bare loop has the same worlds, solver settings and `decimation` physics substeps per control step, with a
constant joint torque and no RMP / observation / reward / reset work. Under zero actions `offsets` holds the
standing pose as the bare loop does, while `ours` lets the target RMP move the legs, so the physics of a moving
robot is part of its cost; `ours-still` runs every RMP kernel with its correction scaled to zero
(`action.rmp_scale=0`): the robot stands as in `offsets`, and still / bare is the cost of our layer alone.
One env-step is one control step of one world (policy steps x worlds).
"""

from __future__ import annotations

import argparse
import time

import newton
import torch
import warp as wp
from newton.solvers import SolverMuJoCo

from warp_quad.env.config import ActionConfig, EnvConfig
from warp_quad.env.model import quiet_iteration_warnings
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.env.robot import RobotLayout, default_joint_q, load_robot_builder
from warp_quad.utils.cli_args import add_device_argument, add_output_argument


def _sync(device: wp.context.Device):
    wp.synchronize_device(device)


MODES = {  # the env's action settings of each timed mode
    "offsets": {"mode": "offsets"},
    "ours": {"mode": "ours"},
    "ours-still": {"mode": "ours", "rmp_scale": 0.0},
}


def zero_actions(env: QuadrupedEnv):
    offsets = torch.zeros(env.num_envs, 4, 3, device=env.device)
    if env.action_layer.uses_choice:  # ours: every leg on its target RMP
        return torch.zeros(env.num_envs, 4, dtype=torch.long, device=env.device), offsets
    return offsets


def time_env(num_envs: int, device: str, steps: int, mode: str = "offsets", warmup: int = 5) -> dict:
    memory = _MemoryProbe(device)
    action = ActionConfig(**MODES[mode])
    env = QuadrupedEnv(EnvConfig(num_envs=num_envs, device=device, action=action), randomize=True)
    env.reset()
    actions = zero_actions(env)
    for _ in range(warmup):
        env.step(actions)
    _sync(env.wp_device)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    _sync(env.wp_device)
    seconds = time.perf_counter() - start
    return {
        "env_steps_per_s": steps * num_envs / seconds,
        "ms_per_step": 1e3 * seconds / steps,
        "graph": env.graph_captured,
        "memory": memory.read(num_envs),
    }


def time_bare_newton(num_envs: int, device: str, steps: int, warmup: int = 5) -> dict:
    """The same physics with nothing of ours: SolverMuJoCo.step x decimation per control step."""
    cfg = EnvConfig(num_envs=num_envs, device=device)
    dev = wp.get_device(cfg.device)
    memory = _MemoryProbe(device)
    with wp.ScopedDevice(dev):
        robot = load_robot_builder(cfg.asset, cfg.sim.self_collisions)
        # the bare loop holds the standing pose with Newton's own position drives (same gains as our PD law)
        for dof in range(6, robot.joint_dof_count):
            robot.joint_target_ke[dof] = cfg.sim.stiffness
            robot.joint_target_kd[dof] = cfg.sim.damping
            robot.joint_target_mode[dof] = int(newton.JointTargetMode.POSITION)
        builder = newton.ModelBuilder()
        SolverMuJoCo.register_custom_attributes(builder)
        builder.replicate(robot, num_envs)
        builder.add_ground_plane()
        model = builder.finalize(device=dev)
        layout = RobotLayout(model)
        q = model.joint_q.numpy().reshape(num_envs, layout.coords_per_world)
        q[:, layout.root_coord + 2] = 0.57
        q[:, layout.joint_coord.ravel()] = default_joint_q().ravel()
        model.joint_q.assign(q.ravel())
        solver = SolverMuJoCo(
            model,
            njmax=cfg.sim.njmax,
            nconmax=cfg.sim.nconmax,
            iterations=cfg.sim.solver_iterations,
            ls_iterations=cfg.sim.ls_iterations,
            tolerance=cfg.sim.solver_tolerance,
            ls_tolerance=cfg.sim.ls_tolerance,
            cone=cfg.sim.cone,
            impratio=cfg.sim.impratio,
        )
        quiet_iteration_warnings(solver)
        s0, s1, control = model.state(), model.state(), model.control()
        control.joint_target_q.assign(model.joint_q)
        newton.eval_fk(model, model.joint_q, model.joint_qd, s0)
        state = {"s0": s0, "s1": s1}

        def control_step():
            for _ in range(cfg.sim.decimation):
                solver.step(state["s0"], state["s1"], control, None, cfg.sim.dt)
                state["s0"], state["s1"] = state["s1"], state["s0"]

        graph = None
        control_step()
        if dev.is_cuda and cfg.sim.decimation % 2 == 0:
            with wp.ScopedCapture(device=dev) as capture:
                control_step()
            graph = capture.graph
        run = (lambda: wp.capture_launch(graph)) if graph is not None else control_step
        for _ in range(warmup):
            run()
        _sync(dev)
        start = time.perf_counter()
        for _ in range(steps):
            run()
        _sync(dev)
        seconds = time.perf_counter() - start
    return {
        "env_steps_per_s": steps * num_envs / seconds,
        "ms_per_step": 1e3 * seconds / steps,
        "graph": graph is not None,
        "memory": memory.read(num_envs),
    }


class _MemoryProbe:
    """GPU memory one measurement holds: made before the env is built, read after its timed steps.

    Warp allocates the env's buffers, Newton's model and the MuJoCo Warp solver from its memory pool, so their size is
    the growth of `wp.get_mempool_used_mem_current` (live bytes); torch's part (the views are Warp's, so only what
    torch allocates itself) is `torch.cuda.max_memory_allocated` after a peak reset. `device_used_bytes` is what the
    driver reports in use on the whole card at the end (`torch.cuda.mem_get_info`, as nvidia-smi shows it): an upper
    bound that also holds the CUDA context, graphs and memory the pools keep reserved.
    """

    def __init__(self, device: str):
        self.device = wp.get_device(device)
        if not self.device.is_cuda:
            return
        import gc

        gc.collect()  # the previous measurement's env is garbage: do not count it
        wp.synchronize_device(self.device)
        torch.cuda.reset_peak_memory_stats(torch.device(str(self.device)))
        self.warp_before = int(wp.get_mempool_used_mem_current(self.device))

    def read(self, num_envs: int) -> dict | None:
        if not self.device.is_cuda:
            return None
        torch_device = torch.device(str(self.device))
        warp_live = int(wp.get_mempool_used_mem_current(self.device)) - self.warp_before
        torch_peak = int(torch.cuda.max_memory_allocated(torch_device))
        free, total = torch.cuda.mem_get_info(torch_device)
        return {
            "warp_live_bytes": warp_live,
            "torch_peak_bytes": torch_peak,
            "bytes_per_world": (warp_live + torch_peak) / num_envs,
            "device_used_bytes": int(total - free),
            "device_total_bytes": int(total),
        }


def run(device: str, num_envs: list[int], steps: int, modes=tuple(MODES)) -> list[dict]:
    rows = []
    for n in num_envs:
        bare = time_bare_newton(n, device, steps)
        row = {"num_envs": n, "bare_newton": bare}
        for mode in modes:
            ours = time_env(n, device, steps, mode=mode)
            ours["overhead_vs_bare"] = bare["env_steps_per_s"] / ours["env_steps_per_s"]
            row[mode] = ours
        rows.append(row)
        print(format_row(row, modes), flush=True)
    return rows


def format_header(modes=tuple(MODES)) -> str:
    cols = (
        ["worlds", "bare Newton env-steps/s"]
        + [f"{m} env-steps/s (x bare cost)" for m in modes]
        + ["GPU memory per world (bare / " + " / ".join(modes) + ")"]
    )
    return "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols)


def _per_world_text(result: dict) -> str:
    memory = result.get("memory")
    return "—" if memory is None else f"{memory['bytes_per_world'] / 1024:,.0f} KiB"


def format_row(row: dict, modes=tuple(MODES)) -> str:
    cells = [str(row["num_envs"]), f"{row['bare_newton']['env_steps_per_s']:,.0f}"]
    for m in modes:
        if m in row:
            cells.append(f"{row[m]['env_steps_per_s']:,.0f} ({row[m]['overhead_vs_bare']:.2f}x)")
    cells.append(" / ".join(_per_world_text(row[k]) for k in ("bare_newton", *modes) if k in row))
    return "| " + " | ".join(cells) + " |"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_device_argument(parser, "cpu or cuda:N", default="cpu")
    parser.add_argument("--num-envs", default="16,64", help="comma-separated world counts (e.g. 256,1024,4096,16384)")
    parser.add_argument("--steps", type=int, default=100, help="timed control steps per measurement")
    parser.add_argument(
        "--modes", default="offsets,ours,ours-still", help=f"action modes of our env to time: {', '.join(MODES)}"
    )
    add_output_argument(parser, "JSON output path (default runs/bench/env_<device>.json)")


def main(args: argparse.Namespace) -> int:
    from warp_quad.bench.records import record_header, record_path
    from warp_quad.utils.atomic_io import write_json_atomic
    from warp_quad.utils.config import ConfigError
    from warp_quad.utils.devices import check_device

    try:
        device = check_device(args.device)
    except ConfigError as err:
        raise SystemExit(f"bench env: {err}") from None
    try:
        sizes = [int(s) for s in args.num_envs.split(",") if s.strip()]
    except ValueError:
        raise SystemExit(f"bench env: --num-envs must be comma-separated integers, got {args.num_envs!r}") from None
    if not sizes or min(sizes) < 1 or args.steps < 1:
        raise SystemExit("bench env: world counts and --steps must be positive")
    modes = tuple(m.strip() for m in args.modes.split(",") if m.strip())
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise SystemExit(f"bench env: unknown mode(s) {bad}; allowed: {', '.join(MODES)}")
    wp.config.log_level = wp.LOG_WARNING
    info = {
        **record_header(device),
        "settings": {
            "steps": args.steps,
            "decimation": EnvConfig().sim.decimation,
            "dt": EnvConfig().sim.dt,
            "randomize": True,
            "actions": "zeros",
        },
    }
    print(
        f"env benchmark on {device} ({info['device_name']}); newton {info['newton_version']}, warp "
        f"{info['warp_version']}"
    )
    print(format_header(modes))
    rows = run(device, sizes, args.steps, modes=modes)
    out = record_path(args.out, "env", device)
    write_json_atomic(out, {**info, "results": rows})
    print(f"wrote {out}")
    return 0
