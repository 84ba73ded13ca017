"""MAPPO: centralised critic, decentralised multi-head actors, PPO's clipped objective per agent.

One class serves all three methods; they differ only in the MethodView (methods.py): the number of
learner agents, whether the actor has a choice head, and the shapes. With A = 1 and no choice head
this is plain PPO.

Per agent a and env-step t the actor's joint log-probability is log pi(k, u | o) = log pi_cat(k | o)
+ log pi_gauss(u | o), and the loss of a mini-batch is (CleanRL's ppo_continuous_action, per agent):

    ratio          = exp(log pi_new - log pi_old)                                    [B, A]
    surrogate_loss = mean(max(-adv * ratio, -adv * clip(ratio, 1 - eps, 1 + eps)))
    value_loss     = mean(max((v - R)^2, (v_old + clip(v - v_old, -eps, eps) - R)^2))   (normalised space)
    loss           = surrogate_loss + c_v * value_loss - c_k * H_choice - c_u * H_continuous

followed by a global gradient-norm clip and Adam; the learning rate follows rsl_rl's KL rule, evaluated on the
device (`adapt_learning_rate`): the learning rate is a 0-d tensor that Adam reads, so a mini-batch step never
waits for the host. On CUDA Adam is the fused kernel and the networks' matmuls run in TF32 or bf16
(`learner.precision`); one host read per update collects the logged means.
"""

from __future__ import annotations

import contextlib
import math

import torch
from torch import nn

from warp_quad.learn.config import LearnerConfig
from warp_quad.learn.distributed import RankGroup
from warp_quad.learn.networks import ActorCritic
from warp_quad.learn.normalization import ValueNormalizer
from warp_quad.learn.storage import RolloutStorage


def adapt_learning_rate(learning_rate: torch.Tensor, kl: torch.Tensor, cfg: LearnerConfig) -> None:
    """rsl_rl's adaptive rule, in place on the device: lr / 1.5 when KL > 2 desired_kl, lr * 1.5 when
    0 < KL < desired_kl / 2, within [min_learning_rate, max_learning_rate]."""
    lower = torch.clamp(learning_rate / 1.5, min=cfg.min_learning_rate)
    higher = torch.clamp(learning_rate * 1.5, max=cfg.max_learning_rate)
    kl = kl.to(learning_rate.dtype)
    updated = torch.where(
        kl > cfg.desired_kl * 2.0, lower, torch.where((kl > 0.0) & (kl < cfg.desired_kl / 2.0), higher, learning_rate)
    )
    learning_rate.copy_(updated)


def autocast_context(device: torch.device, precision: str):
    """bf16 autocast of the networks on CUDA for precision "bf16"; a no-op otherwise (TF32 is a global flag)."""
    if device.type == "cuda" and precision == "bf16":
        return torch.autocast("cuda", dtype=torch.bfloat16, cache_enabled=False)  # no weight cache: graph-safe
    return contextlib.nullcontext()


def configure_matmul_precision(device: torch.device, precision: str) -> None:
    """TF32 matmuls on CUDA unless precision is "fp32" (this process's setting; the CPU is unaffected)."""
    if device.type == "cuda":
        torch.backends.cuda.matmul.allow_tf32 = precision != "fp32"
        torch.backends.cudnn.allow_tf32 = precision != "fp32"


class MAPPO:
    def __init__(
        self,
        policy: ActorCritic,
        cfg: LearnerConfig,
        num_envs: int,
        device: torch.device | str,
        ranks: RankGroup | None = None,
    ):
        self.policy = policy
        self.cfg = cfg
        self.device = torch.device(device)
        # a tensor that Adam reads and the KL rule updates in place, both on the device (float32 for the fused CUDA
        # kernel; float64 on the CPU, where it then steps exactly as a Python float)
        lr_dtype = torch.float32 if self.device.type == "cuda" else torch.float64
        self.learning_rate_tensor = torch.tensor(float(cfg.learning_rate), dtype=lr_dtype, device=self.device)
        # a graphed update (learner.graph_update, CUDA, one rank) needs Adam's step counts on the device
        self.graph_update = bool(cfg.graph_update) and self.device.type == "cuda" and ranks is None
        fused = {"fused": True, "capturable": self.graph_update} if self.device.type == "cuda" else {}
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=self.learning_rate_tensor, **fused)
        self.graphed_step = None  # GraphedMiniBatchStep, made at the first update
        # the rollout's policy step as a CUDA graph (learner.graph_act; CUDA, one rank)
        self.graph_act = bool(cfg.graph_act) and self.device.type == "cuda" and ranks is None
        self.graphed_act = None  # GraphedPolicyStep, made at the first act
        configure_matmul_precision(self.device, cfg.precision)
        self.value_normalizer = ValueNormalizer((), beta=cfg.value_norm_beta).to(self.device)
        # the continuous entropy bonus's weight; a device tensor that a graphed update reads, refilled every
        # iteration when it decays (learner.entropy_decay_samples)
        self.continuous_entropy_weight = torch.tensor(float(cfg.entropy_coef_continuous), device=self.device)
        # data-parallel (learn/distributed.py): same start, then gradients, KL and statistics averaged over ranks
        self.ranks = ranks
        if ranks is not None:
            ranks.broadcast_module(policy)
            for normalizer in (policy.obs_normalizer, policy.state_normalizer, self.value_normalizer):
                normalizer.ranks = ranks
        self.storage = RolloutStorage(
            cfg.num_steps_per_env,
            num_envs,
            policy.num_agents,
            policy.actor.in_dim,
            policy.state_dim,
            policy.num_choices,
            policy.action_dim,
            self.device,
        )

    # ---------------------------------------------------------------------------- rollout

    def autocast(self):
        """The networks' precision context (bf16 autocast on CUDA for precision "bf16", else a no-op)."""
        return autocast_context(self.device, self.cfg.precision)

    @property
    def learning_rate(self) -> float:
        return float(self.learning_rate_tensor)

    @learning_rate.setter
    def learning_rate(self, value: float) -> None:
        self.learning_rate_tensor.fill_(float(value))

    def _denormalized_values(self, critic_input: torch.Tensor) -> torch.Tensor:
        with self.autocast():
            values = self.policy.values(critic_input).float()  # [N, A], normalised space
        return self.value_normalizer.denormalize(values) if self.cfg.normalize_values else values

    def _actor(self, actor_input: torch.Tensor):
        """The actor's distribution, its parameters in float32 whatever the matmul precision."""
        with self.autocast():
            dist = self.policy.actor(actor_input)
        if dist.mean.dtype != torch.float32:
            logits = None if dist.logits is None else dist.logits.float()
            dist = type(dist)(logits, dist.mean.float(), dist.std.float(), dist.bound)
        return dist

    @torch.no_grad()
    def act(self, actor_obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Sample actions for actor_obs [N, A, d] / state [N, s] and record the policy step; returns the choice and
        the env action (for the tanh head the squashed sample; the storage keeps the pre-squash one). With
        `learner.graph_act` on CUDA a replayed graph (learn/graphed_act.py) whose outputs the next step overwrites."""
        if not self.graph_act:
            return self.policy_step(actor_obs, state)
        from warp_quad.learn.graphed_act import GraphedPolicyStep

        if self.graphed_act is None or not self.graphed_act.fits(actor_obs, state):
            self.graphed_act = GraphedPolicyStep(self, actor_obs, state)
        self.storage.check_room()
        return self.graphed_act.step(actor_obs, state)

    def policy_step(
        self, actor_obs: torch.Tensor, state: torch.Tensor, slot: torch.Tensor | None = None
    ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """The eager policy step of act(); with `slot` (a [1] device index) the storage row it writes."""
        actor_input = self.policy.actor_input(actor_obs, update_stats=True)  # [N, A, d']
        critic_input = self.policy.critic_input(state, update_stats=True)  # [N, s]
        dist = self._actor(actor_input)
        choice, action = dist.sample()  # [N, A], [N, A, C]
        self.storage.add_policy_step(
            actor_input,
            critic_input,
            choice,
            action,
            dist.log_prob(choice, action),
            self._denormalized_values(critic_input),
            dist.logits,
            dist.mean,
            dist.std,
            slot=slot,
        )
        return choice, dist.env_action(action)

    @torch.no_grad()
    def process_env_step(
        self,
        rewards: torch.Tensor,  # [N, A]
        terminated: torch.Tensor,  # [N]
        truncated: torch.Tensor,  # [N]
        terminal_state: torch.Tensor | None,  # [N, s], valid where truncated
    ) -> None:
        time_out = truncated & ~terminated  # a fall at the time limit is still a fall
        if terminal_state is None:
            if bool(time_out.any()):
                raise KeyError('truncated episodes need info["terminal_state"] to bootstrap their values')
            bootstrap = torch.zeros_like(rewards)
        else:
            terminal_values = self._denormalized_values(self.policy.critic_input(terminal_state))  # [N, A]
            bootstrap = torch.where(time_out.unsqueeze(-1), terminal_values, 0.0)
        self.storage.add_env_step(rewards, terminated, truncated, bootstrap)

    @torch.no_grad()
    def compute_returns(self, last_state: torch.Tensor) -> None:
        last_values = self._denormalized_values(self.policy.critic_input(last_state))
        self.storage.compute_returns(last_values, self.cfg.gamma, self.cfg.lam)

    # ---------------------------------------------------------------------------- update

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """PPO losses of one mini-batch (see the module docstring); tensors keep their graph."""
        cfg = self.cfg
        dist = self._actor(batch["actor_inputs"])  # over [B, A]
        new_log_probs = dist.log_prob(batch.get("choices"), batch["actions"])  # [B, A]
        choice_entropy = dist.choice_entropy().mean()
        continuous_entropy = dist.continuous_entropy().mean()

        advantages = batch["advantages"]  # [B, A]
        log_ratio = new_log_probs - batch["log_probs"]
        ratio = torch.exp(log_ratio)
        surrogate = -advantages * ratio
        surrogate_clipped = -advantages * torch.clamp(ratio, 1.0 - cfg.clip_param, 1.0 + cfg.clip_param)
        surrogate_loss = torch.max(surrogate, surrogate_clipped).mean()

        with self.autocast():
            values = self.policy.values(batch["critic_inputs"]).float()  # [B, A], normalised space
        returns = batch["returns_normalized"]
        if cfg.use_clipped_value_loss:
            old_values = batch["values_normalized"]
            values_clipped = old_values + (values - old_values).clamp(-cfg.clip_param, cfg.clip_param)
            value_loss = torch.max((values - returns).square(), (values_clipped - returns).square()).mean()
        else:
            value_loss = (values - returns).square().mean()

        loss = (
            surrogate_loss
            + cfg.value_loss_coef * value_loss
            - cfg.entropy_coef_discrete * choice_entropy
            - self._continuous_entropy_coef() * continuous_entropy
        )
        with torch.no_grad():
            kl = dist.kl_from(batch.get("choice_logits"), batch["action_mean"], batch["action_std"]).mean()
            clip_fraction = ((ratio - 1.0).abs() > cfg.clip_param).float().mean()
        return {
            "loss": loss,
            "surrogate_loss": surrogate_loss,
            "value_loss": value_loss,
            "entropy_choice": choice_entropy,
            "entropy_continuous": continuous_entropy,
            "kl": kl,
            "clip_fraction": clip_fraction,
        }

    def _continuous_entropy_coef(self) -> float | torch.Tensor:
        # a constant bonus stays a Python constant, as it always was; a decaying one is read from the device
        return (
            self.continuous_entropy_weight if self.cfg.entropy_decay_samples > 0 else self.cfg.entropy_coef_continuous
        )

    def continuous_entropy_coef_at(self, samples: float) -> float:
        """The continuous entropy bonus's weight after `samples` training samples (learner.entropy_decay_samples)."""
        cfg = self.cfg
        if cfg.entropy_decay_samples <= 0:
            return float(cfg.entropy_coef_continuous)
        return float(cfg.entropy_coef_continuous) * max(0.0, 1.0 - samples / cfg.entropy_decay_samples)

    def set_training_samples(self, samples: float) -> float:
        """Set the continuous entropy bonus for an update after `samples` training samples; returns its weight."""
        weight = self.continuous_entropy_coef_at(samples)
        self.continuous_entropy_weight.fill_(weight)
        return weight

    def prepare_update(self) -> None:
        """Fit the value normaliser to this rollout's returns and standardise the advantages."""
        storage = self.storage
        if self.cfg.normalize_values:
            self.value_normalizer.update(storage.returns)
        if self.cfg.normalize_advantages:
            advantages = storage.advantages
            if self.ranks is None:
                mean, std = advantages.mean(), advantages.std()
            else:
                mean, std = self.ranks.mean_std(advantages)  # over every rank's rollout
            storage.advantages.copy_((advantages - mean) / (std + 1e-8))

    def normalized_targets(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Add the value targets in the critic's normalised space (with the updated statistics)."""
        if self.cfg.normalize_values:
            batch["returns_normalized"] = self.value_normalizer.normalize(batch["returns"])
            batch["values_normalized"] = self.value_normalizer.normalize(batch["values"])
        else:
            batch["returns_normalized"] = batch["returns"]
            batch["values_normalized"] = batch["values"]
        return batch

    def update(self) -> dict[str, float]:
        """PPO on the stored rollout (prepare_update + optimize); returns mean metrics; clears the storage."""
        self.prepare_update()
        metrics = self.optimize()
        self.storage.clear()
        return metrics

    def optimize(self) -> dict[str, float]:
        """Epochs x mini-batches of gradient steps on the prepared rollout; returns mean metrics."""
        totals: dict[str, torch.Tensor] = {}
        num_updates = 0
        for losses in self._mini_batch_steps():
            for name, value in losses.items():
                totals[name] = totals.get(name, 0.0) + value.detach()
            num_updates += 1
        # the losses, and the rollout's mean squared exploration noise in the env's action space (for the tanh head
        # the Gaussian's std is not that noise), as means over ranks
        names = list(totals)
        with torch.no_grad():
            means = torch.cat(
                [
                    torch.stack([totals[name].double() for name in names]) / num_updates,
                    self.action_noise_square().double().reshape(1),
                ]
            )
        if self.ranks is not None:
            self.ranks.mean_(means)
        # one host read: those, the learning rate and the std the next rollout samples with
        extra = torch.stack(
            [
                means[-1].sqrt(),
                self.learning_rate_tensor.double(),
                self.policy.actor.log_std().detach().exp().mean().double(),
            ]
        )
        values = torch.cat([means[:-1], extra]).tolist()
        metrics = dict(zip([*names, "action_noise", "learning_rate", "action_std"], values))
        if not math.isfinite(metrics["loss"]):
            raise FloatingPointError(
                f"PPO update produced a non-finite loss ({metrics}); lower learner.learning_rate or check the rewards"
            )
        return metrics

    def _mini_batch_steps(self):
        """One gradient step per mini-batch (eager, or replayed as a CUDA graph); yields each step's losses."""
        cfg = self.cfg
        if self.graph_update:
            from warp_quad.learn.graphed_update import GraphedMiniBatchStep

            for index in self.storage.mini_batch_indices(cfg.num_mini_batches, cfg.num_learning_epochs):
                if self.graphed_step is None:
                    self.graphed_step = GraphedMiniBatchStep(self, self.storage.flat(), index.numel())
                yield self.graphed_step.step(index)
            return
        for batch in self.storage.mini_batches(cfg.num_mini_batches, cfg.num_learning_epochs):
            self.optimizer.zero_grad(set_to_none=True)
            yield self.gradient_step(batch)

    def gradient_step(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Losses, backward into zeroed (or unset) gradients, the KL rule (rsl_rl: shrink the step when the policy
        moved too far), gradient clipping and Adam's step on one mini-batch; returns its losses."""
        losses = self.losses(self.normalized_targets(batch))
        losses["loss"].backward()
        kl = losses["kl"]
        if self.ranks is not None:  # one all-reduce: every rank steps with the same gradient and learning rate
            kl = self.ranks.average_gradients(self.policy.parameters(), kl)[0]
        if self.cfg.schedule == "adaptive":
            adapt_learning_rate(self.learning_rate_tensor, kl, self.cfg)
        nn.utils.clip_grad_norm_(self.policy.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        return losses

    def action_noise_square(self) -> torch.Tensor:
        """Mean squared distance [] of the stored rollout's env actions from the deterministic ones (the mean's)."""
        bound = self.policy.actor.action_bound
        sampled, mean = self.storage.actions, self.storage.action_mean
        if bound is not None:
            sampled, mean = bound * torch.tanh(sampled), bound * torch.tanh(mean)
        return (sampled - mean).square().mean()

    # ---------------------------------------------------------------------------- checkpoints

    def state_dict(self) -> dict:
        return {
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "value_normalizer": self.value_normalizer.state_dict(),
            "learning_rate": self.learning_rate,  # a float, as in older checkpoints
        }

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.value_normalizer.load_state_dict(state["value_normalizer"])
        self.learning_rate = float(state["learning_rate"])
        for group in self.optimizer.param_groups:  # the loaded groups hold a copy (or an older float): read ours
            group["lr"] = self.learning_rate_tensor
            if self.device.type == "cuda":
                group["capturable"] = self.graph_update  # a checkpoint's own flag is not this run's
        self.graphed_step = None  # Adam's state tensors were replaced: capture again
        self.graphed_act = None
