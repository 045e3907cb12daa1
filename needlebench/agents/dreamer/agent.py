"""DreamerV2 and DreamerfD: the agent that owns a world model, an actor-critic and the replays.

One training update (:meth:`Dreamer.update`) takes a policy batch (sampled from the policy's
and, as in the authors' code, the demonstrations' episodes: ``cfg.demos_in_replay``) and, for
DreamerfD, a demonstration batch. ``cfg.update = "authors"`` (their train call): a world-model
step on each batch (:mod:`.world_model`), then an actor and a critic step imagining from each
batch's posteriors, with behaviour cloning on the demonstrations in both (:mod:`.behavior`).
``"fused"``: one world-model step on both batches, one actor and critic step from all states.

Actions inside the world model are 10-way one-hots: the 9 task actions plus idle, which is what
the Virtual Clutch executes for the first ``h_clutch`` steps.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ...seeds import acting_stream, demo_seed, episode_key, training_seed
from ...tasks.actions import N_ACTIONS
from ..base import Agent, Callback, EnvFactory, check_checkpoint, same_config
from ..collector import Collector, executed_action
from ..demos import collect_demos
from ..replay import Replay, observation_arrays
from . import checkpoint
from .behavior import ActorCritic
from .config import COMPATIBLE_FIELDS, DreamerConfig, supervision
from .nets import scale_image
from .rssm import sample_index
from .world_model import WorldModel

WM_ACTIONS = N_ACTIONS + 1  # + idle
log = logging.getLogger(__name__)


class Dreamer(Agent):
    """DreamerfD (``cfg.demos``, ``cfg.bc``) or plain DreamerV2, per its config."""

    prefix_stable = True  # train's step budget is only its loop's bound

    def __init__(self, cfg: DreamerConfig, name: str = "dreamerfd", seed: int = 0,
                 device: str | None = None) -> None:
        super().__init__(seed)
        self.cfg, self.name = cfg, name
        self.obs_mode, self.h_clutch, self.preset = cfg.obs, cfg.h_clutch, cfg.preset
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.wm = WorldModel(cfg, WM_ACTIONS).to(self.device)
        self.ac = ActorCritic(cfg, self.wm.rssm.feat_dim, N_ACTIONS, WM_ACTIONS).to(self.device)
        self._replay: Replay | None = None  # the training replay (its size is checkpointed)
        self._resume_episodes: int | None = None  # replay episodes of the loaded checkpoint
        self._state = None  # acting state: (latent, previous action, step)
        self._key = 0  # the evaluation episode's key (seeds its samples)
        self._acting_only = False  # loaded from save_acting's weights: acts, never trains

    def config(self) -> dict:
        return self.cfg.to_dict()

    @property
    def supervision(self) -> str:
        return supervision(self.cfg.to_dict())

    def compatible_fields(self) -> dict:
        return dict(COMPATIBLE_FIELDS)

    @property
    def actor(self) -> torch.nn.Module:
        return self.ac.actor

    # ------------------------------------------------------------ acting

    def reset(self) -> None:
        self._state = None

    def _tensor_obs(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        image, scalars = observation_arrays(obs, self.obs_mode)
        img = scale_image(torch.as_tensor(image, device=self.device))[None]
        return img, torch.as_tensor(scalars, device=self.device)[None]

    @torch.no_grad()
    def _policy(self, obs, state, sample: bool, sample_latent: bool | None = None):
        """One filtering step and an action (sampled, else the actor's mode; latents sampled
        per ``sample_latent``, by default as the actions); returns (action, new state)."""
        sample_latent = sample if sample_latent is None else sample_latent
        if state is None:
            latent, prev, t = self.wm.rssm.initial(1, self.device), torch.zeros(1, WM_ACTIONS,
                                                                                device=self.device), 0
            first = torch.ones(1, device=self.device)
        else:
            latent, prev, t = state
            first = torch.zeros(1, device=self.device)
        img, scalars = self._tensor_obs(obs)
        latent, _ = self.wm.rssm.obs_step(latent, prev, self.wm.embed(img, scalars), first,
                                          sample=sample_latent)
        logits = self.actor(self.wm.rssm.feat(latent)).float()
        if sample:
            action = int(sample_index(logits.softmax(-1)))
        else:
            action = int(logits.argmax(-1))
        executed = executed_action(action, t, self.h_clutch)
        prev = F.one_hot(torch.tensor([executed], device=self.device), WM_ACTIONS).float()
        return action, (latent, prev, t + 1)

    def act(self, obs) -> int:
        """An evaluation action: the actor's mode (greedy, as the authors evaluate), or a
        sample as in training (``cfg.eval_sample``). Latents are sampled, as in DreamerV2's
        evaluation, unless ``cfg.eval_state_mean``.

        Samples come from :func:`~needlebench.seeds.acting_stream` (agent seed, the episode's
        first observation, step), so each episode replays alone and the training random state
        is left alone.
        """
        cfg = self.cfg
        sample_latent = not cfg.eval_state_mean
        if not (cfg.eval_sample or sample_latent):
            action, self._state = self._policy(obs, self._state, sample=False)
            return action
        if self._state is None:
            self._key = episode_key(obs)
        step = 0 if self._state is None else self._state[2]
        seed = acting_stream(self.seed, self._key, step).generate_state(1)[0]
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(int(seed))
            action, self._state = self._policy(obs, self._state, cfg.eval_sample, sample_latent)
        return action

    # ------------------------------------------------------------ learning

    def _batch(self, replay: Replay, also: Replay | None = None) -> dict[str, torch.Tensor]:
        raw = replay.sample(self.cfg.batch, self.cfg.length, self.rng, also)
        d = self.device
        action = F.one_hot(torch.as_tensor(raw["action"], device=d).long(), WM_ACTIONS).float()
        first = torch.as_tensor(raw["is_first"], device=d).float()
        return {
            "image": scale_image(torch.as_tensor(raw["image"], device=d)),
            "scalars": torch.as_tensor(raw["scalars"], device=d).float(),
            "action": action * (1 - first).unsqueeze(-1),
            "action_index": torch.as_tensor(raw["action"], device=d).long(),
            "good": torch.as_tensor(raw["good"], device=d).long(),
            "reward": torch.as_tensor(raw["reward"], device=d).float(),
            "is_first": first,
            "is_terminal": torch.as_tensor(raw["is_terminal"], device=d).float(),
        }

    def update(self, replay: Replay, demos: Replay | None = None) -> dict[str, float]:
        """One update of ``cfg.update``'s kind (see :class:`DreamerConfig`); the losses.

        ``authors``: the second actor and critic step's metrics are prefixed ``demo_start/``;
        ``model_loss`` is the two world-model steps' losses summed, as ``fused``'s.
        The BC term of both actor steps uses the demonstration batch's posteriors from its
        world-model step (the authors' code filters that batch again after the step).
        """
        also = demos if self.cfg.demos_in_replay else None
        batches = {}
        if len(replay) + len(also or []) >= self.cfg.length:
            batches["policy"] = self._batch(replay, also)
        if demos is not None:
            batches["demo"] = self._batch(demos)
        posts, metrics = self._model_steps(batches)
        demo = (posts["demo"], batches["demo"]) if demos is not None else None
        if self.cfg.update == "fused":
            metrics.update(self._behave(posts.values(), batches.values(), demo))
        else:
            for name in batches:
                m = self._behave([posts[name]], [batches[name]], demo)
                prefix = "" if name == next(iter(batches)) else "demo_start/"
                metrics.update({prefix + k: v for k, v in m.items()})
        values = torch.stack([v.float() for v in metrics.values()]).tolist()  # one sync
        return dict(zip(metrics, values))

    def _model_steps(self, batches: dict) -> tuple[dict, dict[str, torch.Tensor]]:
        """The world-model step(s): one on every batch (``fused``) or one per batch; their
        posteriors by batch, and metrics (``model_loss`` summed over the steps)."""
        if self.cfg.update == "fused":
            return self.wm.train_step(batches)
        posts, metrics, model_loss = {}, {}, []
        for name, batch in batches.items():
            post, m = self.wm.train_step({name: batch})
            posts.update(post)
            model_loss.append(m.pop("model_loss"))
            metrics.update(m)
        metrics["model_loss"] = sum(model_loss)
        return posts, metrics

    def _behave(self, posts, batches, demo) -> dict[str, torch.Tensor]:
        """One actor and critic step imagining from every state of ``posts``."""
        posts, batches = list(posts), list(batches)
        start = {k: torch.cat([p[k].detach().flatten(0, 1) for p in posts]) for k in posts[0]}
        cont0 = torch.cat([(1 - b["is_terminal"]).flatten() for b in batches])
        return self.ac.train_step(self.wm, start, cont0, demo)

    def train(self, make_env: EnvFactory, steps: int, callback: Callback, run_dir: Path,
              start_step: int = 0, demo_steps: int = 0) -> None:
        """Collect, learn every ``train_every`` steps, call ``callback`` after every step.

        The callback gets the update metrics (means over each burst of updates, ``train/*``)
        and each finished training episode's return, length and success (``episode/*``).
        Finished episodes are on disk (``run_dir/replay``), so a resumed run (``start_step``
        > 0, weights restored by the runner) keeps the replay its checkpoint had; episodes
        finished after the checkpoint, or by an attempt that never reached one, are dropped, so
        a run never learns from more environment steps than it counts.
        """
        if self._acting_only:
            raise ValueError(f"agent {self.name!r} holds acting weights only (a shipped "
                             "checkpoint): it evaluates, but cannot train or resume")
        cfg = self.cfg
        run_dir = Path(run_dir)
        replay = self._replay = Replay(run_dir / "replay")
        if start_step == 0:
            replay.truncate(0)
        elif self._resume_episodes is not None:
            replay.truncate(self._resume_episodes)
        demos = None
        if cfg.demos and demo_steps > 0:
            log.info("demonstrations: collecting %d steps with the scripted demonstrator",
                     demo_steps)
            demos = collect_demos(make_env, demo_steps, run_dir / "demos", self.obs_mode,
                                  seed=demo_seed(self.seed), sets=cfg.bc_set)
            log.info("demonstrations: %d steps in %d episodes", len(demos), demos.n_episodes)
        collector = Collector(make_env(), self.obs_mode, replay)
        episode = replay.n_episodes  # finished episodes (a resumed run lost the one running)
        obs = collector.reset(training_seed(self.seed, episode))
        # A resumed run has pretrained already; without pretraining the first burst is as any.
        state, pretrained = None, start_step > 0 or cfg.pretrain_updates == 0
        ret, length = 0.0, 0
        try:
            for t in range(start_step, steps):
                action, state = self._policy(obs, state, sample=True)
                obs, reward, terminated, truncated, info = collector.step(action)
                ret, length, scalars = ret + reward, length + 1, {}
                if terminated or truncated:
                    scalars = {"episode/return": ret, "episode/length": length,
                               "episode/success": float(bool(info.get("is_success")))}
                    ret, length, episode = 0.0, 0, episode + 1
                    obs = collector.reset(training_seed(self.seed, episode))
                    state = None
                if (t + 1) % cfg.train_every == 0 and len(replay) + len(demos or []) >= cfg.length:
                    n = cfg.train_updates
                    if not pretrained:
                        n, pretrained = cfg.pretrain_updates, True
                        burst = self._pretrain(replay, demos, n)
                    else:
                        burst = [self.update(replay, demos) for _ in range(n)]
                    for key in (burst[-1] if burst else ()):
                        mean = np.mean([m[key] for m in burst if key in m])
                        scalars[f"train/{key}"] = float(mean)
                callback(t + 1, scalars)
        finally:
            collector.close()

    def _pretrain(self, replay: Replay, demos: Replay | None, n: int) -> list[dict]:
        """The first burst (``pretrain_updates``, on the demonstrations), logged as it goes."""
        log.info("pretraining: %d updates", n)
        burst = []
        for k in range(n):
            burst.append(self.update(replay, demos))
            if (k + 1) % max(1, n // 4) == 0 and k + 1 < n:
                log.info("pretraining: %d/%d updates", k + 1, n)
        log.info("training: %d updates every %d steps", self.cfg.train_updates,
                 self.cfg.train_every)
        return burst

    # ------------------------------------------------------------ persistence

    def save(self, directory: Path) -> None:
        super().save(directory)
        checkpoint.write(Path(directory), checkpoint.training_state(self))

    def save_acting(self, directory: Path) -> None:
        """The encoder, RSSM and actor, all that :meth:`act` reads (:mod:`.checkpoint`)."""
        super().save(directory)
        checkpoint.write(Path(directory), checkpoint.acting_state(self))

    def load(self, directory: Path) -> None:
        info = check_checkpoint(directory, self.name)
        if not same_config(self.cfg.to_dict(), info.get("config") or {}, self.compatible_fields()):
            raise ValueError(f"checkpoint {str(directory)!r} was trained with another config "
                             f"(preset {info.get('config', {}).get('preset')!r})")
        self._acting_only = checkpoint.restore(self, Path(directory))
