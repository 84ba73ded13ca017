"""How a trained policy fares when the physics solver gets fewer iterations (docs/ENVIRONMENT.md, "Solver iterations").

    python tools/solver_study.py CKPT OUT [--settings 10/10,4/6,10/10/1e-5] [--episodes 64] [--seed 1]
                                          [--device cpu] [--probe-worlds 16] [--probe-seconds 5] [--episode-seconds S]
                                          [--env sim.impratio=1 ...]

For each `iterations/ls_iterations[/tolerance]` setting (the tolerance is env.sim.solver_tolerance, the policy's
own when left out): the policy's evaluation (warp_quad.eval.engine.evaluate, the
evaluate command's record) in an env whose MuJoCo Warp solver is capped there, written to
OUT/<task>_<method>_solver<I>-<L>[-tol<T>]_seed<K>.json; and a probe of the solver's own iteration counts:
--probe-worlds worlds run the policy for --probe-seconds, and after each control step the iterations the solver ran
in its last physics substep are read per world (`solver_niter`; a host copy per step, which training never does).
The probe's histogram and the share of solves that hit the cap go into OUT/solver_study.json, beside each
evaluation's success and COM deviation. --env KEY=VALUE items (env config keys, e.g. sim.cone=pyramidal) change the
physics of every setting, and the study records them. OUT must not exist.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def setting(text: str) -> tuple[int, int, float | None]:
    parts = text.split("/")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        iterations, ls_iterations = int(parts[0]), int(parts[1])
        tolerance = float(parts[2]) if len(parts) == 3 else None
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected ITERATIONS/LS_ITERATIONS[/TOLERANCE] such as 4/6 or 10/10/1e-5, got {text!r}"
        ) from None
    if iterations < 1 or ls_iterations < 1:
        raise argparse.ArgumentTypeError(f"iterations must be >= 1, got {text!r}")
    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise argparse.ArgumentTypeError(f"the tolerance must be > 0 and finite, got {text!r}")
    return iterations, ls_iterations, tolerance


def with_solver(policy, iterations: int, ls_iterations: int, tolerance: float | None = None, env: tuple = ()):
    """The policy in an env whose solver is capped at iterations / ls_iterations, with the `env` key=value items."""
    from warp_quad.utils.config import apply_overrides

    env_config = apply_overrides(policy.env_config, list(env), source="--env") if env else policy.env_config
    sim = {"solver_iterations": iterations, "ls_iterations": ls_iterations}
    if tolerance is not None:
        sim["solver_tolerance"] = tolerance
    return dataclasses.replace(policy, env_config=apply_overrides(env_config, {"sim": sim}, source="study"))


def probe_iterations(policy, *, worlds: int, seconds: float, device: str, seed: int) -> dict:
    """Histogram of the solver's iteration counts over `worlds` worlds and `seconds` of the policy walking."""
    import numpy as np

    from warp_quad.eval.rollout import stepped_env

    steps = stepped_env(policy, num_envs=worlds, seconds=seconds, device=device, seed=seed)
    counts = np.concatenate([env.solver.mjw_data.solver_niter.numpy().copy() for env, _terminated in steps])
    cap = int(policy.env_config.sim.solver_iterations)
    histogram = np.bincount(counts, minlength=cap + 1)
    return {
        "solves": int(counts.size),
        "histogram": histogram.tolist(),
        "mean": float(counts.mean()),
        "at_cap": float((counts >= cap).mean()),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python tools/solver_study.py", description=__doc__.split("\n\n")[1])
    parser.add_argument("checkpoint", help="learner checkpoint or exported policy")
    parser.add_argument("out", help="output folder (must not exist)")
    parser.add_argument("--settings", default="10/10,4/6", help="comma-separated ITERATIONS/LS_ITERATIONS[/TOLERANCE]")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--probe-worlds", type=int, default=16)
    parser.add_argument("--probe-seconds", type=float, default=5.0)
    parser.add_argument("--episode-seconds", type=float, help="override the task's time limit (smoke tests only)")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="env config item, repeatable")
    args = parser.parse_args(argv)
    try:
        settings = [setting(part) for part in args.settings.split(",")]
    except argparse.ArgumentTypeError as error:
        parser.error(f"--settings: {error}")
    out = Path(args.out)
    if out.exists():
        parser.error(f"{out} exists: choose a new folder")

    from warp_quad.env.config import SimConfig
    from warp_quad.eval.engine import evaluate
    from warp_quad.eval.rollout import load_policy
    from warp_quad.utils.atomic_io import write_json_atomic
    from warp_quad.utils.config import ConfigError

    base = load_policy(args.checkpoint, args.device)
    try:  # every setting's config, checked before the first rollout
        policies = [with_solver(base, *s, env=tuple(args.env)) for s in settings]
    except ConfigError as error:
        parser.error(str(error))
    default_tolerance = SimConfig().solver_tolerance
    out.mkdir(parents=True)
    study = {"checkpoint": args.checkpoint, "device": args.device, "seed": args.seed, "env": args.env, "settings": []}
    for (iterations, ls_iterations, _), policy in zip(settings, policies):
        tolerance = float(policy.env_config.sim.solver_tolerance)
        label = f"{iterations}/{ls_iterations}/{tolerance:g}"
        started = time.perf_counter()
        probe = probe_iterations(
            policy, worlds=args.probe_worlds, seconds=args.probe_seconds, device=args.device, seed=args.seed
        )
        record = evaluate(
            policy,
            episodes=args.episodes,
            device=args.device,
            seed=args.seed,
            randomize=True,
            episode_seconds=args.episode_seconds,
        )
        tol = "" if tolerance == default_tolerance else f"-tol{tolerance:g}"  # the default's files keep their names
        name = f"{policy.task}_{policy.method}_solver{iterations}-{ls_iterations}{tol}_seed{args.seed}.json"
        write_json_atomic(out / name, record)
        row = {
            "iterations": iterations,
            "ls_iterations": ls_iterations,
            "solver_tolerance": tolerance,
            "probe": probe,
            "evaluation": name,
            "success": record["success"]["rate"],
            "tracking_success": record["tracking_success"]["rate"],
            "com_abs_dev_cm": [100.0 * v for v in record["com_abs_dev"]["mean"]],
            "seconds": time.perf_counter() - started,
        }
        study["settings"].append(row)
        print(
            f"{label}: success {row['success']:.3f}, tracking {row['tracking_success']:.3f}, "
            f"COM {'/'.join(f'{v:.2f}' for v in row['com_abs_dev_cm'])} cm; solver iterations mean "
            f"{probe['mean']:.2f}, at the cap in {100 * probe['at_cap']:.1f} % of {probe['solves']} solves",
            flush=True,
        )
        write_json_atomic(out / "solver_study.json", study)
    return 0


if __name__ == "__main__":
    sys.exit(main())
