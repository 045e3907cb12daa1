"""DreamerV2 and DreamerfD: world model, actor-critic in imagination, BC on demonstrations.

One training update (:meth:`Dreamer.update`):

1. world-model loss (image NLL, reward MSE, discount Bernoulli on γ·(1 − terminal), balanced KL)
   on a policy batch, plus on a demonstration batch for DreamerfD; one optimiser step;
2. imagination of ``horizon`` steps from every posterior state of both batches (detached: the
   actor and critic never step the world model);
3. actor: REINFORCE with the slow critic as baseline (β_r), entropy bonus (β_e), and for
   DreamerfD behaviour cloning (β_bc) — the NLL of the demonstrated action that *follows* each
   demo posterior state; critic: regression on λ-returns, slow copy every 100 updates.

Actions inside the world model are 10-way one-hots: the 9 task actions plus idle, which is what
the Virtual Clutch executes for the first ``h_clutch`` steps.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ...tasks.needle_pick import IDLE, N_ACTIONS
from ..base import Agent, Callback, EnvFactory, check_checkpoint
from .config import DreamerConfig
from .nets import MLP, ConvDecoder, ConvEncoder, scale_image
from .replay import N_SCALARS, Replay, make_step, observation_arrays
from .rssm import RSSM, kl_balance

WM_ACTIONS = N_ACTIONS + 1  # + idle


def lambda_return(reward: torch.Tensor, value: torch.Tensor, discount: torch.Tensor,
                  lam: float) -> torch.Tensor:
    """λ-returns for ``t < H``: ``reward[t]``/``discount[t]`` follow state t, ``value`` has H + 1."""
    out, last = [], value[-1]
    for t in reversed(range(reward.shape[0])):
        last = reward[t] + discount[t] * ((1 - lam) * value[t + 1] + lam * last)
        out.append(last)
    return torch.stack(out[::-1])


class WorldModel(nn.Module):
    def __init__(self, cfg: DreamerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = ConvEncoder(cfg.cnn_depth)
        embed = self.encoder.out_dim
        self.mixed = cfg.obs == "mixed"
        if self.mixed:  # the DreamerV2 baseline: scalars through an MLP encoder
            self.scalar_encoder = MLP(N_SCALARS, cfg.units, cfg.units, 1)
            embed += cfg.units
        self.rssm = RSSM(embed, WM_ACTIONS, cfg.deter, cfg.stoch, cfg.classes, cfg.units)
        feat = self.rssm.feat_dim
        self.decoder = ConvDecoder(feat, cfg.cnn_depth)
        self.reward = MLP(feat, 1, cfg.units, cfg.layers)
        self.discount = MLP(feat, 1, cfg.units, cfg.layers)

    def embed(self, image: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        e = self.encoder(image)
        if self.mixed:
            e = torch.cat([e, self.scalar_encoder(scalars)], -1)
        return e

    def loss(self, data: dict[str, torch.Tensor]):
        cfg = self.cfg
        embed = self.embed(data["image"], data["scalars"])
        post, prior = self.rssm.observe(embed, data["action"], data["is_first"])
        feat = self.rssm.feat(post)
        image_nll = 0.5 * (self.decoder(feat).float() - data["image"]).pow(2).sum((-3, -2, -1))
        reward_loss = 0.5 * (self.reward(feat).squeeze(-1).float() - data["reward"]).pow(2)
        cont = cfg.discount * (1.0 - data["is_terminal"])
        disc_loss = F.binary_cross_entropy_with_logits(
            self.discount(feat).squeeze(-1).float(), cont, reduction="none")
        kl = kl_balance(post["logits"].float(), prior["logits"].float(), cfg.kl_balance,
                        cfg.free_nats)
        loss = (image_nll + cfg.reward_scale * reward_loss + disc_loss + cfg.kl_scale * kl).mean()
        metrics = {"image_nll": image_nll.mean().item(), "reward_loss": reward_loss.mean().item(),
                   "discount_loss": disc_loss.mean().item(), "kl": kl.mean().item()}
        return loss, post, metrics


class Dreamer(Agent):
    """DreamerfD (``cfg.demos``, ``cfg.bc``) or plain DreamerV2, per its config."""

    def __init__(self, cfg: DreamerConfig, name: str = "dreamerfd", seed: int = 0,
                 device: str | None = None) -> None:
        super().__init__(seed)
        self.cfg, self.name = cfg, name
        self.obs_mode, self.h_clutch, self.preset = cfg.obs, cfg.h_clutch, cfg.preset
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.wm = WorldModel(cfg).to(self.device)
        feat = self.wm.rssm.feat_dim
        self.actor = MLP(feat, N_ACTIONS, cfg.units, cfg.layers).to(self.device)
        self.critic = MLP(feat, 1, cfg.units, cfg.layers).to(self.device)
        self.slow_critic = copy.deepcopy(self.critic).requires_grad_(False)
        opt = lambda params, lr: torch.optim.AdamW(params, lr=lr, eps=cfg.adam_eps,  # noqa: E731
                                                   weight_decay=cfg.weight_decay)
        self.opt_model = opt(self.wm.parameters(), cfg.lr_model)
        self.opt_actor = opt(self.actor.parameters(), cfg.lr_actor)
        self.opt_critic = opt(self.critic.parameters(), cfg.lr_critic)
        self.updates = 0
        self._state = None  # acting state: (latent, previous action, step)
        self._episodes = 0  # episodes acted in (seeds the evaluation samples)

    def config(self) -> dict:
        return self.cfg.to_dict()

    # ------------------------------------------------------------ acting

    def reset(self) -> None:
        self._state = None
        self._episodes += 1

    def _tensor_obs(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        image, scalars = observation_arrays(obs, self.obs_mode)
        img = scale_image(torch.as_tensor(image, device=self.device))[None]
        return img, torch.as_tensor(scalars, device=self.device)[None]

    @torch.no_grad()
    def _policy(self, obs, state, sample: bool):
        """One filtering step and an action; returns (action, new state)."""
        if state is None:
            latent, prev, t = self.wm.rssm.initial(1, self.device), torch.zeros(1, WM_ACTIONS,
                                                                                device=self.device), 0
            first = torch.ones(1, device=self.device)
        else:
            latent, prev, t = state
            first = torch.zeros(1, device=self.device)
        img, scalars = self._tensor_obs(obs)
        latent, _ = self.wm.rssm.obs_step(latent, prev, self.wm.embed(img, scalars), first,
                                          sample=sample)
        logits = self.actor(self.wm.rssm.feat(latent)).float()
        if sample:
            action = int(torch.distributions.Categorical(logits=logits).sample())
        else:
            action = int(logits.argmax(-1))
        executed = IDLE if t < self.h_clutch else action  # what the Virtual Clutch sends
        prev = F.one_hot(torch.tensor([executed], device=self.device), WM_ACTIONS).float()
        return action, (latent, prev, t + 1)

    def act(self, obs) -> int:
        """An evaluation action: a sample of the policy as in training (``cfg.eval_sample``),
        or the greedy mode of latents and actions.

        Samples come from a stream seeded by (agent seed, episode, step), so an evaluation is
        reproducible and leaves the training random state alone.
        """
        if not self.cfg.eval_sample:
            action, self._state = self._policy(obs, self._state, sample=False)
            return action
        step = 0 if self._state is None else self._state[2]
        seed = np.random.SeedSequence([self.seed, self._episodes, step]).generate_state(1)[0]
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(int(seed))
            action, self._state = self._policy(obs, self._state, sample=True)
        return action

    # ------------------------------------------------------------ learning

    def _batch(self, replay: Replay) -> dict[str, torch.Tensor]:
        raw = replay.sample(self.cfg.batch, self.cfg.length, self.rng)
        d = self.device
        action = F.one_hot(torch.as_tensor(raw["action"], device=d).long(), WM_ACTIONS).float()
        first = torch.as_tensor(raw["is_first"], device=d).float()
        return {
            "image": scale_image(torch.as_tensor(raw["image"], device=d)),
            "scalars": torch.as_tensor(raw["scalars"], device=d).float(),
            "action": action * (1 - first).unsqueeze(-1),
            "action_index": torch.as_tensor(raw["action"], device=d).long(),
            "reward": torch.as_tensor(raw["reward"], device=d).float(),
            "is_first": first,
            "is_terminal": torch.as_tensor(raw["is_terminal"], device=d).float(),
        }

    def _imagine(self, start: dict[str, torch.Tensor]):
        """Roll the prior forward with actor samples; everything detached from the model."""
        rssm, state = self.wm.rssm, start
        feats, actions = [rssm.feat(state)], []
        with torch.no_grad():
            for _ in range(self.cfg.horizon):
                logits = self.actor(feats[-1]).float()
                a = torch.distributions.Categorical(logits=logits).sample()
                actions.append(a)
                state = rssm.img_step(state, F.one_hot(a, WM_ACTIONS).float())
                feats.append(rssm.feat(state))
        return torch.stack(feats), torch.stack(actions)

    def bc_loss(self, feat: torch.Tensor, data: dict[str, torch.Tensor]) -> torch.Tensor:
        """NLL of the demonstrated action that follows each posterior state.

        The action stored at step t + 1 is the one taken after observing step t; it is a target
        only within one episode and when it was the demonstrator's own (not the clutch's idle).
        """
        target = data["action_index"][:, 1:]
        valid = (target < N_ACTIONS) & (data["is_first"][:, 1:] == 0)
        logits = self.actor(feat[:, :-1]).float()
        nll = F.cross_entropy(logits.reshape(-1, N_ACTIONS), target.clamp(max=N_ACTIONS - 1)
                              .reshape(-1), reduction="none").reshape(target.shape)
        return (nll * valid).sum() / valid.sum().clamp(min=1)

    def update(self, replay: Replay, demos: Replay | None = None) -> dict[str, float]:
        cfg = self.cfg
        sources = {"policy": replay} if len(replay) >= cfg.length else {}
        if demos is not None:
            sources["demo"] = demos
        batches = [self._batch(source) for source in sources.values()]
        autocast = torch.autocast("cuda", dtype=torch.bfloat16, enabled=self.device.type == "cuda")
        with autocast:
            losses, posts = [], []
            metrics: dict[str, float] = {}
            for name, data in zip(sources, batches):
                loss, post, m = self.wm.loss(data)
                losses.append(loss)
                posts.append(post)
                metrics.update({f"{name}_{key}": value for key, value in m.items()})
        self._step(self.opt_model, sum(losses), self.wm)
        metrics["model_loss"] = float(sum(loss.item() for loss in losses))

        with autocast:
            start = {k: torch.cat([p[k].detach().flatten(0, 1) for p in posts]) for k in posts[0]}
            cont0 = torch.cat([(1 - d["is_terminal"]).flatten() for d in batches])
            feats, actions = self._imagine(start)
            with torch.no_grad():
                reward = self.wm.reward(feats[1:]).squeeze(-1).float()
                disc = torch.sigmoid(self.wm.discount(feats[1:]).squeeze(-1).float())
                value = self.slow_critic(feats).squeeze(-1).float()
                target = lambda_return(reward, value, disc, cfg.lam)
                weight = torch.cumprod(torch.cat([cont0[None], disc[:-1]]), 0)
            logits = self.actor(feats[:-1]).float()
            dist = torch.distributions.Categorical(logits=logits)
            advantage = (target - value[:-1]).detach()
            actor_loss = -(weight * (cfg.reinforce * dist.log_prob(actions) * advantage
                                     + cfg.entropy * dist.entropy())).mean()
            if demos is not None and cfg.bc > 0:
                demo_feat = self.wm.rssm.feat({k: v.detach() for k, v in posts[-1].items()})
                bc = self.bc_loss(demo_feat, batches[-1])
                actor_loss = actor_loss + cfg.bc * bc
                metrics["bc_loss"] = bc.item()
            critic_loss = 0.5 * (weight * (self.critic(feats[:-1]).squeeze(-1).float()
                                           - target).pow(2)).mean()
        self._step(self.opt_actor, actor_loss, self.actor)
        self._step(self.opt_critic, critic_loss, self.critic)
        self.updates += 1
        if self.updates % cfg.slow_critic_every == 0:
            self.slow_critic.load_state_dict(self.critic.state_dict())
        metrics.update(actor_loss=actor_loss.item(), critic_loss=critic_loss.item(),
                       entropy=dist.entropy().mean().item())
        return metrics

    def _step(self, opt: torch.optim.Optimizer, loss: torch.Tensor, module: nn.Module) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(module.parameters(), self.cfg.grad_clip)
        opt.step()

    def train(self, make_env: EnvFactory, steps: int, callback: Callback, run_dir: Path,
              start_step: int = 0, demo_steps: int = 0) -> None:
        """Collect, learn every ``train_every`` steps, call ``callback`` after every step.

        The callback gets the update metrics (means over each burst of updates, ``train/*``)
        and each finished training episode's return, length and success (``episode/*``).
        Finished episodes are on disk (``run_dir/replay``), so a resumed run (``start_step``
        > 0, weights restored by the runner) keeps all of its replay but the episode that was
        running when it stopped.
        """
        from ...demos import collect_demos

        cfg = self.cfg
        run_dir = Path(run_dir)
        replay = Replay(run_dir / "replay")
        demos = None
        if cfg.demos and demo_steps > 0:
            demos = collect_demos(make_env, demo_steps, run_dir / "demos", self.obs_mode,
                                  seed=10_000 + self.seed)
        env = make_env()
        obs, _ = env.reset(seed=self.seed + start_step)
        self._add(replay, obs, IDLE, 0.0, first=True)
        state, pretrained = None, start_step > 0  # a resumed run has pretrained already
        ret, length = 0.0, 0
        try:
            for t in range(start_step, steps):
                action, state = self._policy(obs, state, sample=True)
                obs, reward, terminated, truncated, info = env.step(action)
                executed = IDLE if info.get("clutch_engaged") else action
                done = terminated or truncated
                self._add(replay, obs, executed, reward, last=done, terminal=terminated)
                ret, length, scalars = ret + float(reward), length + 1, {}
                if done:
                    scalars = {"episode/return": ret, "episode/length": length,
                               "episode/success": float(bool(info.get("is_success")))}
                    ret, length = 0.0, 0
                    obs, _ = env.reset()
                    state = None
                    self._add(replay, obs, IDLE, 0.0, first=True)
                if (t + 1) % cfg.train_every == 0 and len(replay) + len(demos or []) >= cfg.length:
                    n = cfg.train_updates
                    if not pretrained:
                        n, pretrained = cfg.pretrain_updates, True
                    burst = [self.update(replay, demos) for _ in range(n)]
                    for key in burst[-1]:
                        mean = np.mean([m[key] for m in burst if key in m])
                        scalars[f"train/{key}"] = float(mean)
                callback(t + 1, scalars)
        finally:
            env.close()

    def _add(self, replay: Replay, obs, action: int, reward: float, first: bool = False,
             last: bool = False, terminal: bool = False) -> None:
        replay.add(make_step(obs, self.obs_mode, action, reward, first, last, terminal))

    # ------------------------------------------------------------ persistence

    def save(self, directory: Path) -> None:
        super().save(directory)
        state = {
            "wm": self.wm.state_dict(), "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(), "slow_critic": self.slow_critic.state_dict(),
            "opt_model": self.opt_model.state_dict(), "opt_actor": self.opt_actor.state_dict(),
            "opt_critic": self.opt_critic.state_dict(), "updates": self.updates, "seed": self.seed,
            "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
        }
        tmp = Path(directory) / "model.pt.tmp"
        torch.save(state, tmp)
        tmp.replace(Path(directory) / "model.pt")

    def load(self, directory: Path) -> None:
        info = check_checkpoint(directory, self.name)
        if info.get("config") != self.cfg.to_dict():
            raise ValueError(f"checkpoint {str(directory)!r} was trained with another config "
                             f"(preset {info.get('config', {}).get('preset')!r})")
        state = torch.load(Path(directory) / "model.pt", map_location=self.device,
                           weights_only=False)
        for key in ("wm", "actor", "critic", "slow_critic", "opt_model", "opt_actor",
                    "opt_critic"):
            getattr(self, key).load_state_dict(state[key])
        self.updates, self.seed = state["updates"], state["seed"]
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
