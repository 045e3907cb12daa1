"""``bc`` and ``dagger``: a policy cloned from the scripted demonstrator's actions.

``bc`` learns from the protocol's demonstrations only (the same episodes, from the same seeds
and through the same observations and Virtual Clutch, as DreamerfD's): ``bc_updates``
cross-entropy updates before the first step, then ``round_updates`` more every ``chunk``
training steps (which only count: it never acts in training). ``dagger`` starts as ``bc``, then
spends the training steps in rounds of ``chunk`` policy steps (fresh episodes each round, the
demonstrator's action executed with probability β), labels every visited state with the
demonstrator's action (it reads the simulator: an expert queried online), aggregates and makes
the round's ``round_updates`` updates on everything labelled so far: the same updates as
``bc``'s, on more data.
"""

from __future__ import annotations

import copy
import logging
from collections import deque
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ...atomic import atomic_path
from ...seeds import acting_stream, demo_seed, episode_key, training_seed
from ...tasks.actions import IDLE
from ...untrusted import load_torch
from ..base import Agent, Callback, EnvFactory, check_checkpoint
from ..collector import executed_action
from ..replay import observation_arrays
from ..scripted import ScriptedAgent
from .config import COMPATIBLE_FIELDS, CloningConfig, supervision
from .data import Labelled, label_demonstrations, labelled_episode
from .nets import N_PREV, PolicyNet, random_shift

log = logging.getLogger(__name__)


class Cloner(Agent):
    """Behaviour cloning, or DAgger with ``cfg.dagger``."""

    def __init__(self, cfg: CloningConfig, name: str = "bc", seed: int = 0,
                 device: str | None = None) -> None:
        super().__init__(seed)
        self.cfg, self.name, self.preset = cfg, name, cfg.preset
        self.obs_mode, self.h_clutch = cfg.obs, cfg.h_clutch
        self.device = torch.device(device or "cpu")
        torch.manual_seed(seed)
        self.net = PolicyNet(cfg).to(self.device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr,
                                    weight_decay=cfg.weight_decay)
        # The acting weights: the trained ones, or their moving average (``cfg.ema``).
        self.acting = self.net if cfg.ema == 0 else copy.deepcopy(self.net).requires_grad_(False)
        self.rng = np.random.default_rng(seed)
        self.data = Labelled()
        self.progress = {"round": 0, "episodes": 0, "updates": 0}
        self.memory = Memory(self)  # evaluation's; DAgger's roll-outs keep their own
        self.reset()

    @property
    def supervision(self) -> str:
        return supervision(self.cfg.to_dict())

    def config(self) -> dict:
        return self.cfg.to_dict()

    def compatible_fields(self) -> dict:
        return dict(COMPATIBLE_FIELDS)

    # ------------------------------------------------------------ acting

    def reset(self) -> None:
        self.memory.reset()
        self._last: int | None = None

    def act(self, obs) -> int:
        memory = self.memory
        prev = IDLE if self._last is None else executed_action(self._last, memory.t - 1,
                                                               self.h_clutch)
        memory.observe(obs, prev)
        self._last = memory.choose()
        return self._last

    @torch.no_grad()
    def action(self, frames: np.ndarray, prev: int, stream: np.random.SeedSequence | None = None
               ) -> int:
        """The action for ``frames`` (newest first) and the previous executed action: sampled
        at ``cfg.temperature`` from ``stream``'s generator, greedy without one or at 0."""
        obs = torch.as_tensor(frames[None], device=self.device)
        logits = self.acting(obs, self._extra(obs, torch.tensor([prev])))[0].double()
        if stream is None or self.cfg.temperature == 0:
            return int(logits.argmax())
        p = (logits / self.cfg.temperature).softmax(-1).cpu().numpy()
        return int(np.random.default_rng(stream).choice(len(p), p=p / p.sum()))

    def _extra(self, obs: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        """The inputs beside the observations: the DSA image's scalars, the previous action."""
        parts = []
        if self.cfg.obs == "dsa":
            newest = obs[:, 0].cpu().numpy()
            parts.append(torch.as_tensor(np.stack([observation_arrays(o, "dsa")[1]
                                                   for o in newest]), device=self.device))
        if self.cfg.prev_action:
            parts.append(F.one_hot(prev.long().to(self.device), N_PREV).float())
        return torch.cat(parts, -1) if parts else torch.zeros(len(obs), 0, device=self.device)

    # ------------------------------------------------------------ learning

    def loss(self, batch: dict[str, np.ndarray], augment: bool = True
             ) -> dict[str, torch.Tensor]:
        """``action``: cross-entropy on the demonstrator's action (``bc_set``: on its equally
        good set); with ``cfg.aux``, ``aux``: the Huber loss of the predicted offset (steps
        whose offset is unknown left out)."""
        obs = batch["obs"]
        extra = self._extra(torch.as_tensor(obs), torch.as_tensor(batch["prev"]))
        if augment and self.cfg.obs == "dsa":
            obs = random_shift(obs, self.cfg.shift, self.rng)
        obs = torch.as_tensor(obs, device=self.device)
        out = {}
        if self.cfg.aux > 0:
            logits, predicted = self.net(obs, extra, with_aux=True)
            target = torch.as_tensor(batch["aux"], device=self.device)
            known = ~target.isnan().any(-1)
            out["aux"] = (F.smooth_l1_loss(predicted[known], target[known]) if known.any()
                          else predicted.sum() * 0)
        else:
            logits = self.net(obs, extra)
        if not self.cfg.bc_set:
            out["action"] = F.cross_entropy(logits, torch.as_tensor(batch["label"],
                                                                    device=self.device))
            return out
        good = torch.as_tensor(batch["good"], device=self.device)
        mask = (good[:, None] >> torch.arange(logits.shape[-1], device=self.device)) & 1
        logp = logits.log_softmax(-1)
        out["action"] = -torch.logsumexp(logp.masked_fill(mask == 0, -torch.inf), -1).mean()
        return out

    def fit(self, updates: int) -> float:
        """``updates`` steps on the labelled data, the learning rate decaying to zero on a
        cosine; returns the mean action loss of the last tenth."""
        if updates == 0 or len(self.data) == 0:
            return float("nan")
        losses = []
        for k in range(updates):
            for group in self.opt.param_groups:
                group["lr"] = self.cfg.lr * 0.5 * (1 + np.cos(np.pi * k / updates))
            parts = self.loss(self.data.sample(self.cfg.batch, self.cfg.frames, self.rng))
            loss = parts["action"] + self.cfg.aux * parts.get("aux", 0)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            if self.acting is not self.net:
                with torch.no_grad():
                    for avg, p in zip(self.acting.parameters(), self.net.parameters()):
                        avg.lerp_(p, 1 - self.cfg.ema)
            losses.append(parts["action"].item())
        self.progress["updates"] += updates
        return float(np.mean(losses[-max(1, updates // 10):]))

    def train(self, make_env: EnvFactory, steps: int, callback: Callback, run_dir: Path,
              start_step: int = 0, demo_steps: int = 0) -> None:
        """Clone the demonstrations (at step 0), then count steps (``bc``) or run DAgger's
        rounds; ``callback`` after every policy step, with each finished episode's return,
        length and success (``episode/*``) and each round's loss (``train/loss``)."""
        env = make_env()
        expert = ScriptedAgent(env, approach=self.cfg.approach)
        try:
            if start_step == 0:
                self._clone_demos(env, expert, demo_steps)
            if self.cfg.dagger:
                self._dagger(env, expert, start_step, steps, callback)
            else:  # the same updates as DAgger's rounds, on the demonstrations alone
                for t in range(start_step + 1, steps + 1):
                    scalars = {}
                    if t % self.cfg.chunk == 0 or t == steps:
                        scalars["train/loss"] = self.fit(self.cfg.round_updates)
                    callback(t, scalars)
        finally:
            env.close()

    def _clone_demos(self, env, expert: ScriptedAgent, demo_steps: int) -> None:
        log.info("demonstrations: collecting %d steps with the scripted demonstrator",
                 demo_steps)
        episodes = label_demonstrations(env, expert, self.data, demo_steps, demo_seed(self.seed),
                                        self.cfg.bc_set)
        log.info("demonstrations: %d steps in %d episodes; cloning: %d updates",
                 len(self.data), episodes, self.cfg.bc_updates)
        log.info("cloning: loss %.3f", self.fit(self.cfg.bc_updates))

    def _dagger(self, env, expert: ScriptedAgent, t: int, steps: int, callback: Callback) -> None:
        """Rounds of ``chunk`` labelled policy steps, each ending with the round's updates on
        the aggregate (a run resumed inside a round goes on with it)."""
        rollout = Memory(self)
        while t < steps:
            end = min((t // self.cfg.chunk + 1) * self.cfg.chunk, steps)
            if t % self.cfg.chunk == 0:
                self.progress["round"] += 1
            self._round(env, expert, rollout, t, end, callback)
            t = end

    def _round(self, env, expert: ScriptedAgent, rollout: "Memory", t: int, end: int,
               callback: Callback) -> None:
        """Steps ``t`` to ``end`` of a round in fresh episodes, then its updates."""
        cfg, p = self.cfg, self.progress
        beta, rng = cfg.beta_at(p["round"]), np.random.default_rng([self.seed, p["round"], t])
        wins = episodes = 0

        def on_step(result: dict | None) -> None:
            nonlocal t, wins, episodes
            t, scalars = t + 1, {}
            if result is not None:
                scalars = {f"episode/{k}": float(v) for k, v in result.items()}
                wins, episodes = wins + result["success"], episodes + 1
            if t == end:
                scalars["train/loss"] = loss = self.fit(cfg.round_updates)
                log.info("dagger round %d (beta %.3f): %d labelled steps, %d/%d episodes won, "
                         "loss %.3f", p["round"], beta, len(self.data), wins, episodes, loss)
            callback(t, scalars)

        while t < end:
            labelled_episode(env, expert, self.data, training_seed(self.seed, p["episodes"]),
                             policy=rollout, beta=beta, rng=rng, sets=cfg.bc_set,
                             max_steps=end - t, on_step=on_step)
            p["episodes"] += 1

    # ------------------------------------------------------------ persistence

    def save(self, directory: Path) -> None:
        super().save(directory)
        directory = Path(directory)
        state = {"net": self.net.state_dict(), "opt": self.opt.state_dict(),
                 **({} if self.acting is self.net else {"ema": self.acting.state_dict()}),
                 "progress": {k: int(v) for k, v in self.progress.items()},
                 "rng": self.rng.bit_generator.state}
        with atomic_path(directory / "model.pt") as tmp:
            torch.save(state, tmp)
        self.data.save(directory / "labelled.npz")  # bc re-fits it, DAgger adds to it

    def load(self, directory: Path) -> None:
        directory = Path(directory)
        check_checkpoint(directory, self.name)
        path = directory / "model.pt"
        # Tensors and plain data only (numpy numbers too: older checkpoints' progress has them).
        state = load_torch(path, self.device, numpy_arrays=True)
        try:
            self.net.load_state_dict(state["net"])
            if self.acting is not self.net:
                self.acting.load_state_dict(state["ema"])
            self.opt.load_state_dict(state["opt"])
            self.progress = {k: int(v) for k, v in dict(state["progress"]).items()}
            self.rng.bit_generator.state = state["rng"]
        except Exception as exc:  # a file of other shapes or keys: one clear line
            raise ValueError(f"cannot load {str(path)!r}: {type(exc).__name__}: {exc}") from None
        self.data = Labelled.load(directory / "labelled.npz")


class Memory:
    """What a cloner remembers within an episode: its last ``frames`` observations, the
    previous executed action, the step and the episode's sampling key."""

    def __init__(self, agent: Cloner) -> None:
        self.agent = agent
        self.reset()

    def reset(self) -> None:
        self.frames: deque = deque(maxlen=self.agent.cfg.frames)
        self.prev, self.t, self.key = IDLE, 0, 0

    def observe(self, obs, prev: int) -> None:
        """Take in a step's observation and the executed action that led to it."""
        dtype = np.uint8 if self.agent.cfg.obs == "dsa" else np.float32
        frame = np.ascontiguousarray(obs, dtype)
        if not self.frames:
            self.frames.extend([frame] * self.frames.maxlen)
            self.key = episode_key(frame)
        self.frames.appendleft(frame)
        self.prev, self.t = prev, self.t + 1

    def choose(self) -> int:
        stream = acting_stream(self.agent.seed, self.key, self.t)
        return self.agent.action(np.stack(self.frames), self.prev, stream)
