"""The CUDA path: graph-captured control step, no host synchronisation inside a rollout. Skipped without CUDA."""

import math

import pytest
import torch

from warp_quad.env.config import ActionConfig, EnvConfig
from warp_quad.env.quadruped import QuadrupedEnv

pytestmark = pytest.mark.cuda


@pytest.mark.parametrize("mode", ["offsets", "ours"])
def test_rollout_has_no_host_sync_and_matches_cpu_shapes(mode):
    n = 64
    env = QuadrupedEnv(EnvConfig(num_envs=n, device="cuda:0", action=ActionConfig(mode=mode)), randomize=True)
    obs, state = env.reset()
    offsets = torch.zeros(n, 4, 3, device="cuda:0")
    actions = (torch.zeros(n, 4, dtype=torch.long, device="cuda:0"), offsets) if mode == "ours" else offsets
    env.step(actions)  # first step captures the graph
    assert env._graph is not None
    torch.cuda.synchronize()
    total = torch.zeros(n, 4, device="cuda:0")
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(50):
            noise = 0.3 * torch.randn(n, 4, 3, device="cuda:0")
            step_actions = (actions[0], noise) if mode == "ours" else noise
            obs, state, reward, terminated, truncated, info = env.step(step_actions)
            total += reward
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert obs.is_cuda and torch.isfinite(obs).all() and torch.isfinite(total).all()
    assert total.abs().sum() > 0


def test_cuda_and_cpu_agree_on_first_steps():
    results = []
    for device in ("cpu", "cuda:0"):
        env = QuadrupedEnv(task="walk4", num_envs=4, device=device, seed=0, randomize=False)
        env.reset()
        for _ in range(10):
            obs, *_ = env.step(torch.zeros(4, 4, 3, device=device))
        results.append(obs.cpu().clone())
    torch.testing.assert_close(results[0], results[1], atol=2e-3, rtol=1e-3)


# the reference gait's, the trunk height's and the support polygon's costs are launches in the graph; the effort
# term, the swing prior and the updates (the rank update sorts on the device) are torch work beside it
TERMS = [
    {},
    {"gait_weight": 0.1},
    {"height_weight": 0.5, "effort_weight": 0.1, "swing_lift": 0.3, "swing_stride": 1.0},
    {"support_weight": 1.0, "fall_cost": 300.0},
    {"support_weight": 1.0, "fall_cost": 300.0, "update": "rank"},
]


@pytest.mark.parametrize("terms", TERMS)
def test_mpc_planning_loop_has_no_host_sync_and_its_rollout_is_one_graph(terms):
    from warp_quad.mpc.config import PlannerConfig
    from warp_quad.mpc.controller import MPCController

    n = 4
    env = QuadrupedEnv(EnvConfig(num_envs=n, device="cuda:0"), randomize=True)
    cfg = PlannerConfig(samples=32, horizon=8, knots=3, replan_every=2, iterations=2, **terms)
    controller = MPCController(env, cfg, seed=0)
    obs, state = env.reset()
    for _ in range(2):  # first replan: model clone, warm-up rollout and graph capture, all outside the check
        actions, _ = controller(obs, state)
        obs, state, *_ = env.step(actions)
    planner = controller.planner
    assert planner._graph is not None and planner.planning_worlds == n * cfg.samples
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(20):
            actions, _ = controller(obs, state)
            obs, state, reward, terminated, truncated, info = env.step(actions)
    finally:
        torch.cuda.set_sync_debug_mode("default")
    returns = planner.returns_torch.view(n, cfg.samples)
    assert torch.isfinite(returns).all() and (terms or (returns > 0).all())
    assert torch.isfinite(obs).all() and actions.abs().sum() > 0  # the nominal moved off zero
    assert planner.env_steps == 11 * cfg.iterations * n * cfg.samples * cfg.horizon  # 11 replans in 22 steps


def test_random_rmp_choice_is_drawn_inside_the_graph_as_on_the_cpu():
    draws = {}
    for device in ("cpu", "cuda:0"):
        env = QuadrupedEnv(
            EnvConfig(num_envs=8, device=device, seed=2, action=ActionConfig(mode="ours", choice="random")),
            randomize=False,
        )
        env.reset()
        policy_choice = torch.zeros(8, 4, dtype=torch.long, device=device)
        offsets = torch.zeros(8, 4, 3, device=device)
        draws[device] = torch.stack(
            [env.step((policy_choice, offsets))[5]["rmp_choice"].cpu().clone() for _ in range(6)]
        )
        if device != "cpu":
            assert env._graph is not None  # the draws below came from graph replays
    assert torch.equal(draws["cpu"], draws["cuda:0"])  # keyed by (seed, world, leg, step), not by device or launch
    assert not torch.equal(draws["cuda:0"][1], draws["cuda:0"][2]) and draws["cuda:0"].float().mean().item() > 0.2


def _graphed_learner(
    graph_update: bool, distribution: str = "gaussian", precision: str = "fp32", graph_act: bool = False
):
    from warp_quad.learn.config import LearnerConfig
    from warp_quad.learn.mappo import MAPPO
    from warp_quad.learn.networks import ActorCritic, PolicySpec

    cfg = LearnerConfig(
        num_steps_per_env=8,
        num_mini_batches=2,
        num_learning_epochs=4,
        actor_hidden_dims=[64],
        critic_hidden_dims=[64],
        precision=precision,
        graph_update=graph_update,
        graph_act=graph_act,
        distribution=distribution,
        std_mode="bounded" if distribution == "gaussian" else "free",
    )
    torch.manual_seed(0)
    policy = ActorCritic(PolicySpec(4, 5, 6, 2, 3, 1, [64], [64], append_agent_id=True)).to("cuda:0")
    return MAPPO(policy, cfg, 32, "cuda:0")


def _cuda_rollout(alg, seed):
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    n = alg.storage.num_envs
    for _ in range(alg.cfg.num_steps_per_env):
        obs, state = torch.randn(n, 4, 5, generator=g).cuda(), torch.randn(n, 6, generator=g).cuda()
        alg.act(obs, state)
        reward = obs[..., 0] + 0.5 * torch.randn(n, 4, generator=g).cuda()
        done = (torch.rand(n, generator=g) < 0.1).cuda()
        alg.process_env_step(reward, done, torch.zeros_like(done), torch.randn(n, 6, generator=g).cuda())
    alg.compute_returns(torch.randn(n, 6, generator=g).cuda())


def test_graphed_update_takes_the_eager_steps():
    # the Gaussian head draws nothing in its losses, so both learners see the same rollouts and shuffles
    eager, graphed = _graphed_learner(False), _graphed_learner(True)
    assert graphed.graph_update and not eager.graph_update
    for update in range(3):  # 8 mini-batch steps each: 3 eager warm-up steps, a capture, then replays
        metrics = {}
        for name, alg in (("eager", eager), ("graphed", graphed)):
            _cuda_rollout(alg, seed=update)
            metrics[name] = alg.update()
        for key, value in metrics["eager"].items():
            assert metrics["graphed"][key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
    assert graphed.graphed_step.graph is not None
    for a, b in zip(eager.policy.parameters(), graphed.policy.parameters()):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("distribution", ["gaussian", "tanh"])
def test_graphed_policy_step_stores_what_the_eager_one_does(distribution):
    # two rollouts of 8 steps each: 3 eager warm-up steps, a capture, then replays; the noise comes from the graph's
    # own Philox offsets, so the draws are checked for what they must be, the rest for equality with the eager step
    eager, graphed = _graphed_learner(False, distribution), _graphed_learner(False, distribution, graph_act=True)
    assert graphed.graph_act and not eager.graph_act
    for seed in range(2):
        for alg in (eager, graphed):
            _cuda_rollout(alg, seed=seed)
        stored, reference = graphed.storage, eager.storage
        for name in ("actor_inputs", "critic_inputs", "values", "action_mean", "action_std", "choice_logits"):
            torch.testing.assert_close(getattr(stored, name), getattr(reference, name), rtol=1e-5, atol=1e-6)
        for name in ("obs_normalizer", "state_normalizer"):  # the statistics the graph updated in place
            torch.testing.assert_close(getattr(graphed.policy, name).mean, getattr(eager.policy, name).mean)
        dist = graphed._actor(stored.actor_inputs)
        torch.testing.assert_close(
            stored.log_probs, dist.log_prob(stored.choices, stored.actions), rtol=1e-4, atol=1e-4
        )
        noise = (stored.actions - stored.action_mean) / stored.action_std  # [T, N, A, C], standard normal draws
        assert abs(noise.mean().item()) < 0.1 and abs(noise.std().item() - 1.0) < 0.1
        assert not torch.equal(noise[5], noise[6])  # every replay draws afresh
        assert 0.2 < (stored.choices == 1).float().mean().item() < 0.8
        for alg in (eager, graphed):  # no update: its shuffles would follow the RNG's offsets, which the graph moves
            alg.storage.clear()
    assert graphed.graphed_act.graph is not None


@pytest.mark.parametrize("precision", ["fp32", "tf32", "bf16"])
def test_graphed_update_of_the_tanh_head_captures_and_learns(precision):
    # the tanh head's entropy estimate draws noise inside the graph (replayed with fresh Philox offsets), so its
    # stream need not match the eager one: check that it captures and learns, not that it repeats; in every
    # precision, since the graphed update is the default (bf16 autocasts inside the captured step)
    alg = _graphed_learner(True, "tanh", precision)
    start = [p.detach().clone() for p in alg.policy.parameters()]
    for update in range(3):
        _cuda_rollout(alg, seed=update)
        metrics = alg.update()
        assert all(math.isfinite(v) for v in metrics.values()), metrics
    assert alg.graphed_step.graph is not None
    assert all(torch.isfinite(p).all() for p in alg.policy.parameters())
    assert any(not torch.equal(a, p) for a, p in zip(start, alg.policy.parameters()))
