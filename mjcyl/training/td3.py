"""TD3 whose actor can leave a bang-bang local optimum: SB3's TD3 with two terms added to the actor's
loss, each off at 0 (then it is SB3's TD3 step for step, and `make_model` uses SB3's class anyway).

Why (docs/training.md, "h2v and h2h: out of push-and-rock"): the swing-ups start with a back-swing,
−τ_max for 80 ms, and TD3's actor instead learns +τ_max everywhere (push-and-rock). Two things hold it
there. Its tanh saturates (pre-activations of 40-90, where tanh's slope underflows to zero), so no
gradient reaches it; and the critic's Q(s, ·) at the start has a maximum at each end of the torque
range, so the actor's gradient ascent climbs the end it sits at even where the critic rates the other
end higher. Against the first, `saturation_penalty` adds

    saturation_penalty · mean ½ relu(|u| − SATURATION)²,   u the actor's pre-tanh output;

against the second, `action_search` K > 0 evaluates the critic at K torques evenly spaced on
[−1, 1] (in τ_max) and, where the best of them is rated above the actor's action, adds

    search_weight · mean (a − a_best)²   over those states (the others contribute 0),

pulling the actor across the valley, as DQN's max over its three actions does without asking. The
critic's update, the target networks and the delays are SB3's; the policy is saved and played as any
TD3 policy (the same network: nothing here is stored in it).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

SATURATION = 3.0  # pre-activation beyond which the saturation penalty acts: tanh(3) = 0.995 of τ_max


class SearchTD3(TD3):
    """TD3 with the actor-loss terms above; `saturation_penalty`, `action_search`, `search_weight` as
    there, everything else SB3's TD3 arguments."""

    def __init__(
        self, *args, saturation_penalty: float = 0.0, action_search: int = 0, search_weight: float = 1.0, **kwargs
    ):
        self.saturation_penalty = float(saturation_penalty)
        self.action_search = int(action_search)
        self.search_weight = float(search_weight)
        super().__init__(*args, **kwargs)

    def actor_loss(self, observations: torch.Tensor) -> torch.Tensor:
        """−Q1(s, π(s)) and the two terms, on a batch of observations."""
        actor = self.actor
        u = actor.mu[:-1](actor.extract_features(observations, actor.features_extractor))
        action = torch.tanh(u)
        q = self.critic.q1_forward(observations, action)
        loss = -q.mean()
        if self.saturation_penalty:
            loss = loss + self.saturation_penalty * (0.5 * F.relu(u.abs() - SATURATION) ** 2).mean()
        if self.action_search:
            best, better = self.search(observations, q.detach())
            loss = loss + self.search_weight * (better * (action - best) ** 2).mean()
        return loss

    @torch.no_grad()
    def search(self, observations: torch.Tensor, q_actor: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per state: the best of the `action_search` evenly spaced torques by Q1, and 1.0 where it is
        rated above `q_actor`, Q1 of the actor's action (else 0.0); both of shape (batch, 1)."""
        n, k = observations.shape[0], self.action_search
        candidates = torch.linspace(-1.0, 1.0, k, device=observations.device)
        q = self.critic.q1_forward(observations.repeat_interleave(k, dim=0), candidates.repeat(n)[:, None]).view(n, k)
        best_q, index = q.max(dim=1, keepdim=True)
        return candidates[index], (best_q > q_actor).float()

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # SB3's TD3.train (stable-baselines3 2.x) with the actor's loss from actor_loss()
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses = [], []
        assert self.replay_buffer is not None  # SB3's _setup_model() made it, before any train()
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma  # n-step: γⁿ
            with torch.no_grad():
                noise = data.actions.clone().normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = torch.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = torch.min(next_q, dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            critic_loss = sum(F.mse_loss(q, target_q) for q in self.critic(data.observations, data.actions))
            assert isinstance(critic_loss, torch.Tensor)  # a sum over n_critics >= 1 Q-networks, not sum()'s 0
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if self._n_updates % self.policy_delay == 0:
                actor_loss = self.actor_loss(data.observations)
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
