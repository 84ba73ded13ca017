"""RMP kernel throughput: legs/s of the Warp kernels and of the batched torch reference doing the same work.

Cases (B = legs, or leaf evaluations for the leaves):
  composite        the N x 4 leg RMP (N = B / 4 worlds), choice drawn 50/50 per leg (`LegRMP.launch`)
  composite_blend  the same with both leaves summed by their metrics
  target_leaf      the target RMP on B task states
  collision_leaf   the collision RMP on B clearances
  closest_points   segment-segment closest points on B pairs (the collision task map's core)

The torch side is `warp_quad.rmp.reference` in float32 on the same device and inputs. It evaluates both leaves for
every leg and masks by the choice (the batched-torch way; Warp branches per thread), so for `composite` it does
more work by design, and the same work for `composite_blend`. Timings are medians over repeated calls after a
warm-up call, with the device synchronised around each call (wp.synchronize_device / torch.cuda.synchronize).
Warp's CPU backend runs a kernel on one thread, so on the CPU torch gets one thread by default too
(--torch-threads 0 keeps torch's own default).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
import warp as wp

from warp_quad import rmp
from warp_quad.bench.records import record_header, record_path
from warp_quad.kernels.rmp.batched import closest_points_kernel, collision_rmp_kernel, target_rmp_kernel
from warp_quad.rmp import reference as ref
from warp_quad.utils.atomic_io import write_json_atomic
from warp_quad.utils.cli_args import add_device_argument, add_output_argument, add_seed_argument
from warp_quad.utils.config import ConfigError
from warp_quad.utils.devices import check_device

CASES = ("composite", "composite_blend", "target_leaf", "collision_leaf", "closest_points")
SCHEMA = "warp_quad.bench.rmp/1"
DT = 0.02


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_device_argument(parser, "cpu or cuda:N (default cpu)", default="cpu")
    parser.add_argument(
        "--batch",
        default="1024,16384,262144,1048576",
        help="comma-separated batch sizes in legs, multiples of 4 (default %(default)s)",
    )
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    parser.add_argument(
        "--min-time",
        type=float,
        default=1.0,
        help="keep repeating a timed call until this many seconds are spent (default 1.0)",
    )
    parser.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch intra-op threads on the CPU; 0 keeps torch's default (default 1, like Warp)",
    )
    add_output_argument(parser, "JSON output path (default runs/bench/rmp_<device>.json)")
    add_seed_argument(parser, None, type=int)


def _parse_list(text: str, name: str, allowed=None, cast=str) -> list:
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise SystemExit(f"bench rmp: --{name} is empty")
    out = []
    for item in items:
        try:
            value = cast(item)
        except ValueError:
            raise SystemExit(f"bench rmp: --{name} has {item!r}, not a {cast.__name__}") from None
        if allowed is not None and value not in allowed:
            raise SystemExit(f"bench rmp: unknown case {item!r}; allowed: {', '.join(allowed)}")
        out.append(value)
    return out


def _timer(device: str):
    wp_device = wp.get_device(device)

    def sync():
        wp.synchronize_device(wp_device)
        if device.startswith("cuda"):
            torch.cuda.synchronize(torch.device(device))

    def measure(fn, min_time: float, max_runs: int = 200) -> float:
        sync()
        fn()  # warm-up: kernel load / compilation, allocator
        sync()
        times = []
        while not times or (sum(times) < min_time and len(times) < max_runs):
            start = time.perf_counter()
            fn()
            sync()
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    return measure


def _inputs(legs: int, device: str, seed: int) -> dict:
    gen = torch.Generator().manual_seed(seed)
    n = legs // 4
    default_q = torch.tensor([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]])
    com = torch.tensor([-0.009, 0.0, -0.063]) + 0.03 * torch.randn(n, 3, generator=gen)
    data = {
        "q": default_q + 0.3 * torch.randn(n, 4, 3, generator=gen),
        "qd": 1.5 * torch.randn(n, 4, 3, generator=gen),
        "com": com,
        "com_target": com + 0.05 * torch.randn(n, 3, generator=gen),
        "choice": torch.randint(0, 2, (n, 4), generator=gen, dtype=torch.int32),
        "x": 0.1 * torch.randn(legs, 3, generator=gen),
        "xd": torch.randn(legs, 3, generator=gen),
        "x0": 0.1 * torch.randn(legs, 3, generator=gen),
        "dist": 0.2 * torch.rand(legs, generator=gen),
        "dist_rate": torch.randn(legs, generator=gen),
        "p1": torch.randn(legs, 3, generator=gen),
        "q1": torch.randn(legs, 3, generator=gen),
        "p2": torch.randn(legs, 3, generator=gen),
        "q2": torch.randn(legs, 3, generator=gen),
    }
    return {k: v.to(device).contiguous() for k, v in data.items()}


def _case_functions(case: str, d: dict, device: str, geometry: dict, tp, cp):
    """(warp_fn, torch_fn, compare) for one case; compare() gives the max |warp - torch| of the main output."""
    wp_device = wp.get_device(device)
    legs = d["x"].shape[0]
    vec = lambda t: wp.from_torch(t, dtype=wp.vec3)  # noqa: E731
    if case.startswith("composite"):
        blend = case == "composite_blend"
        n = d["q"].shape[0]
        layer = rmp.LegRMP(
            n, geometry, dt=DT, device=device, blend=blend, target_params=tp, collision_params=cp, keep_qdd=False
        )
        args = (vec(d["q"]), vec(d["qd"]), vec(d["com"]), vec(d["com_target"]), wp.from_torch(d["choice"]))
        g = ref.geometry_tensors(rmp.geometry_arrays(geometry), device=device)
        out = {}

        def warp_fn():
            layer.launch(*args)

        def torch_fn():
            out["dq"], _ = ref.leg_rmp(
                d["q"],
                d["qd"],
                d["com"],
                d["com_target"],
                d["choice"],
                g,
                dt=DT,
                target_params=tp,
                collision_params=cp,
                blend=blend,
                reg=rmp.DEFAULT_RESOLVE_REG,
                curvature_fd_step=rmp.DEFAULT_CURVATURE_FD_STEP,
            )

        return warp_fn, torch_fn, lambda: float((layer.dq_torch - out["dq"]).abs().max())
    if case == "target_leaf":
        a = torch.empty(legs, 3, device=device)
        metric = torch.empty(legs, 3, 3, device=device)
        inputs = [vec(d["x"]), vec(d["xd"]), vec(d["x0"]), tp.to_warp(), vec(a), wp.from_torch(metric, dtype=wp.mat33)]
        out = {}

        def warp_fn():
            wp.launch(target_rmp_kernel, dim=legs, inputs=inputs, device=wp_device)

        def torch_fn():
            out["a"], _ = ref.target_rmp(d["x"], d["xd"], d["x0"], tp)

        return warp_fn, torch_fn, lambda: float((a - out["a"]).abs().max())
    if case == "collision_leaf":
        a, m = torch.empty(legs, device=device), torch.empty(legs, device=device)
        inputs = [
            wp.from_torch(d["dist"]),
            wp.from_torch(d["dist_rate"]),
            cp.to_warp(),
            wp.from_torch(a),
            wp.from_torch(m),
        ]
        out = {}

        def warp_fn():
            wp.launch(collision_rmp_kernel, dim=legs, inputs=inputs, device=wp_device)

        def torch_fn():
            out["m"] = ref.collision_rmp(d["dist"], d["dist_rate"], cp)[1]

        return warp_fn, torch_fn, lambda: float((m - out["m"]).abs().max())
    if case == "closest_points":
        s, t, dist = (torch.empty(legs, device=device) for _ in range(3))
        inputs = [
            vec(d["p1"]),
            vec(d["q1"]),
            vec(d["p2"]),
            vec(d["q2"]),
            wp.from_torch(s),
            wp.from_torch(t),
            wp.from_torch(dist),
        ]
        out = {}

        def warp_fn():
            wp.launch(closest_points_kernel, dim=legs, inputs=inputs, device=wp_device)

        def torch_fn():
            out["s"], out["t"] = ref.closest_points(d["p1"], d["q1"], d["p2"], d["q2"])

        return warp_fn, torch_fn, lambda: float(torch.maximum((s - out["s"]).abs(), (t - out["t"]).abs()).max())
    raise ValueError(f"unknown case {case!r}")


def run(
    device: str, batches: list[int], cases: list[str], min_time: float = 1.0, seed: int = 0, geometry=None, log=print
) -> list[dict]:
    """Measure every case at every batch size; returns one row per (case, batch)."""
    geometry = ref.anymal_c_geometry() if geometry is None else geometry
    tp, cp = rmp.TargetRMPParams(), rmp.CollisionRMPParams()
    measure = _timer(device)
    rows = []
    for legs in batches:
        d = _inputs(legs, device, seed)
        for case in cases:
            warp_fn, torch_fn, compare = _case_functions(case, d, device, geometry, tp, cp)
            with torch.inference_mode():
                warp_s = measure(warp_fn, min_time)
                torch_s = measure(torch_fn, min_time)
                diff = compare()
            row = {
                "case": case,
                "legs": legs,
                "warp_s": warp_s,
                "torch_s": torch_s,
                "warp_legs_per_s": legs / warp_s,
                "torch_legs_per_s": legs / torch_s,
                "warp_over_torch": torch_s / warp_s,
                "max_abs_diff": diff,
            }
            rows.append(row)
            log(format_row(row))
        del d
    return rows


def format_header() -> str:
    return f"{'case':<16} {'legs':>9} {'warp legs/s':>13} {'torch legs/s':>13} {'warp/torch':>10} {'max|diff|':>10}"


def format_row(row: dict) -> str:
    return (
        f"{row['case']:<16} {row['legs']:>9d} {row['warp_legs_per_s']:>13.4g} {row['torch_legs_per_s']:>13.4g} "
        f"{row['warp_over_torch']:>9.1f}x {row['max_abs_diff']:>10.2g}"
    )


def main(args: argparse.Namespace) -> int:
    try:
        device = check_device(args.device)
    except ConfigError as err:
        raise SystemExit(f"bench rmp: {err}") from None
    batches = _parse_list(args.batch, "batch", cast=int)
    bad = [b for b in batches if b < 4 or b % 4]
    if bad:
        raise SystemExit(f"bench rmp: batch sizes must be positive multiples of 4 (legs of N x 4 worlds), got {bad}")
    cases = _parse_list(args.cases, "cases", allowed=CASES)
    if not args.min_time >= 0:
        raise SystemExit(f"bench rmp: --min-time must be >= 0, got {args.min_time}")
    if args.torch_threads < 0:
        raise SystemExit(f"bench rmp: --torch-threads must be >= 0, got {args.torch_threads}")
    if device == "cpu" and args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    wp.config.log_level = wp.LOG_WARNING  # keep module-load lines out of the table
    wp.init()

    info = {
        "schema": SCHEMA,
        **record_header(device),
        "torch_threads": torch.get_num_threads(),
        "warp_cpu_threads": 1,
        "settings": {
            "min_time_s": args.min_time,
            "seed": args.seed,
            "dt": DT,
            "geometry": "ANYmal C (docs/ROBOT.md)",
            "params": "TargetRMPParams() / CollisionRMPParams() defaults",
        },
    }
    print(
        f"RMP benchmark on {device} ({info['device_name']}); warp {info['warp_version']}, torch "
        f"{info['torch_version']} ({info['torch_threads']} threads); revision {info['git']['revision']}"
        + (" (dirty)" if info["git"]["dirty"] else "")
    )
    print(format_header())
    rows = run(device, batches, cases, min_time=args.min_time, seed=args.seed)
    out = record_path(args.out, "rmp", device)
    write_json_atomic(out, {**info, "results": rows})
    print(f"wrote {out}")
    return 0
