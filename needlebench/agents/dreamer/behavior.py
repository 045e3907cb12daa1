"""The actor-critic, learned in imagination (DreamerV2), with DreamerfD's behaviour cloning.

From every posterior state of both batches the prior is rolled ``horizon`` steps with actor
samples (detached: the actor and critic never step the world model). Actor: REINFORCE with
the slow critic as baseline (β_r), entropy bonus (β_e), and for DreamerfD behaviour cloning
(β_bc): the NLL of the demonstrated action that *follows* each demo posterior state. Critic:
regression on λ-returns; the slow critic is copied every ``slow_critic_every`` updates.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

from .config import DreamerConfig
from .nets import MLP, autocast, optimiser, step
from .rssm import State, sample_index
from .world_model import WorldModel


def lambda_return(reward: torch.Tensor, value: torch.Tensor, discount: torch.Tensor,
                  lam: float) -> torch.Tensor:
    """λ-returns for ``t < H``: ``reward[t]``/``discount[t]`` follow state t, ``value`` has H + 1."""
    # R_t = r_t + γ_t((1 − λ) v_{t+1} + λ R_{t+1}): the terms that do not depend on R_{t+1}
    # are computed for all t at once; only the recursion runs step by step.
    base = reward + discount * (1 - lam) * value[1:]
    scale = discount * lam
    out, last = [], value[-1]
    for t in reversed(range(reward.shape[0])):
        last = base[t] + scale[t] * last
        out.append(last)
    return torch.stack(out[::-1])


def bc_loss(logits: torch.Tensor, data: dict[str, torch.Tensor], skip: int = 0,
            sets: bool = False) -> torch.Tensor:
    """NLL of the demonstrated action that follows each posterior state.

    ``logits[:, t]`` is the actor's output at demo posterior t < T − 1. The action stored at
    step t + 1 is the one taken after observing step t; it is a target only within one
    episode, when it was the demonstrator's own (not the clutch's idle), and from posterior
    ``skip`` on (the first posteriors of a chunk have seen too little to act on). ``sets``:
    −log Σ π(a) over the demonstrator's equally good actions (``good``) instead.
    """
    actions = logits.shape[-1]
    target = data["action_index"][:, 1:]
    valid = (target < actions) & (data["is_first"][:, 1:] == 0)
    valid[:, :skip] = False
    logp = logits.log_softmax(-1)
    if sets:
        bits = (data["good"][:, 1:, None] >> torch.arange(actions, device=logits.device)) & 1
        some = bits.any(-1)
        valid &= some
        bits = torch.where(some.unsqueeze(-1), bits, 1)  # no set (masked out): finite, no NaN
        nll = -logp.masked_fill(bits == 0, float("-inf")).logsumexp(-1)
    else:
        nll = -logp.gather(-1, target.clamp(max=actions - 1).unsqueeze(-1)).squeeze(-1)
    return torch.where(valid, nll, 0.0).sum() / valid.sum().clamp(min=1)


def _log_prob_entropy(logits: torch.Tensor, index: torch.Tensor
                      ) -> tuple[torch.Tensor, torch.Tensor]:
    logp = logits.log_softmax(-1)
    return logp.gather(-1, index.unsqueeze(-1)).squeeze(-1), -(logp.exp() * logp).sum(-1)


class ActorCritic(nn.Module):
    def __init__(self, cfg: DreamerConfig, feat: int, actions: int, wm_actions: int) -> None:
        super().__init__()
        self.cfg, self.wm_actions = cfg, wm_actions
        self.actor = MLP(feat, actions, cfg.units, cfg.layers)
        self.critic = MLP(feat, 1, cfg.units, cfg.layers)
        self.slow_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.opt_actor = optimiser(self.actor.parameters(), cfg.lr_actor, cfg)
        self.opt_critic = optimiser(self.critic.parameters(), cfg.lr_critic, cfg)
        self.updates = 0

    def imagine(self, wm: WorldModel, start: State) -> tuple[torch.Tensor, torch.Tensor]:
        """Roll the prior forward with actor samples; everything detached from the model."""
        rssm, state = wm.rssm, start
        feats, actions = [rssm.feat(state)], []
        with torch.no_grad():
            for _ in range(self.cfg.horizon):
                a = sample_index(self.actor(feats[-1]).float().softmax(-1))
                actions.append(a)
                state = rssm.img_step(state, F.one_hot(a, self.wm_actions).float())
                feats.append(rssm.feat(state))
        return torch.stack(feats), torch.stack(actions)

    def train_step(self, wm: WorldModel, start: State, cont0: torch.Tensor,
                   demo: tuple[State, dict[str, torch.Tensor]] | None = None
                   ) -> dict[str, torch.Tensor]:
        """One actor and one critic step from the (detached) ``start`` states; ``demo``
        (posteriors, batch) adds behaviour cloning. Returns detached loss tensors."""
        cfg = self.cfg
        metrics = {}
        with autocast(cont0.device):
            feats, actions = self.imagine(wm, start)
            with torch.no_grad():
                reward = wm.reward(feats[1:]).squeeze(-1).float()
                disc = torch.sigmoid(wm.discount(feats[1:]).squeeze(-1).float())
                value = self.slow_critic(feats).squeeze(-1).float()
                target = lambda_return(reward, value, disc, cfg.lam)
                weight = torch.cumprod(torch.cat([cont0[None], disc[:-1]]), 0)
            log_prob, entropy = _log_prob_entropy(self.actor(feats[:-1]).float(), actions)
            advantage = (target - value[:-1]).detach()
            actor_loss = -(weight * (cfg.reinforce * log_prob * advantage
                                     + cfg.entropy * entropy)).mean()
            if demo is not None and cfg.bc > 0:
                post, data = demo
                feat = wm.rssm.feat({k: v.detach() for k, v in post.items()})
                bc = bc_loss(self.actor(feat[:, :-1]).float(), data, cfg.bc_skip, cfg.bc_set)
                actor_loss = actor_loss + cfg.bc * bc
                metrics["bc_loss"] = bc
            critic_loss = 0.5 * (weight * (self.critic(feats[:-1]).squeeze(-1).float()
                                           - target).pow(2)).mean()
        step(self.opt_actor, actor_loss, self.actor, cfg.grad_clip)
        step(self.opt_critic, critic_loss, self.critic, cfg.grad_clip)
        self.updates += 1
        if self.updates % cfg.slow_critic_every == 0:
            self.slow_critic.load_state_dict(self.critic.state_dict())
        metrics.update(actor_loss=actor_loss, critic_loss=critic_loss, entropy=entropy.mean())
        return {k: v.detach() for k, v in metrics.items()}
