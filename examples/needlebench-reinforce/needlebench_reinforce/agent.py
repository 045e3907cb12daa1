"""REINFORCE (with a running-mean baseline) and a small CNN on the 64 x 64 DSA image.

A complete outside agent for needlebench: it declares what it learns from (``supervision``),
the observations it needs (``obs_mode``, ``h_clutch``) and its hyperparameters (``Config``, so
``--set lr=0.001`` works); it trains in its own loop, calling the runner's ``callback`` after
every environment step; it acts greedily (so every evaluation episode is a pure function of its
weights and the episode's seed, which is what ``leaderboard verify`` replays); it saves plain
tensors and loads them with ``weights_only=True``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from needlebench.agents import Agent

N_ACTIONS = 9


@dataclass(frozen=True)
class Config:
    lr: float = 3e-4
    gamma: float = 0.99
    channels: int = 16
    entropy: float = 0.01


class Policy(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        c = channels
        self.net = nn.Sequential(
            nn.Conv2d(3, c, 4, 2), nn.ReLU(), nn.Conv2d(c, 2 * c, 4, 2), nn.ReLU(),
            nn.Conv2d(2 * c, 2 * c, 4, 2), nn.ReLU(), nn.Flatten(),
            nn.Linear(2 * c * 6 * 6, 64), nn.ReLU(), nn.Linear(64, N_ACTIONS))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net(image.permute(0, 3, 1, 2).float() / 255.0)


class Reinforce(Agent):
    """Monte-Carlo policy gradient on the task's reward; greedy when evaluated."""

    name = "reinforce"  # its rows and files; the entry point has the same name
    Config = Config
    obs_mode = "dsa"
    h_clutch = 0
    supervision = "reward"

    def __init__(self, seed: int = 0, config: Config | None = None) -> None:
        super().__init__(seed)
        self.cfg = config = config or Config()
        torch.manual_seed(seed)
        self.policy = Policy(config.channels)
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=config.lr)
        self.baseline = 0.0

    def config(self) -> dict:
        return asdict(self.cfg)

    def _logits(self, obs) -> torch.Tensor:
        return self.policy(torch.as_tensor(np.asarray(obs))[None])[0]

    def act(self, obs) -> int:
        with torch.no_grad():
            return int(self._logits(obs).argmax())

    def train(self, make_env, steps, callback, run_dir, start_step=0, demo_steps=0) -> None:
        env, cfg = make_env(), self.cfg
        rng = np.random.default_rng([self.seed, start_step])
        t, episode = start_step, 0
        try:
            while t < steps:
                obs, _ = env.reset(seed=int(rng.integers(2**31)))
                logps, entropies, rewards, done = [], [], [], False
                while not done and t < steps:
                    dist = torch.distributions.Categorical(logits=self._logits(obs))
                    action = dist.sample()
                    obs, reward, terminated, truncated, info = env.step(int(action))
                    logps.append(dist.log_prob(action))
                    entropies.append(dist.entropy())
                    rewards.append(float(reward))
                    done, t = terminated or truncated, t + 1
                    scalars = {"episode/return": sum(rewards)} if done else None
                    callback(t, scalars)
                returns, g = [], 0.0
                for r in reversed(rewards):
                    g = r + cfg.gamma * g
                    returns.append(g)
                returns = torch.tensor(returns[::-1])
                self.baseline = 0.9 * self.baseline + 0.1 * float(returns.mean())
                loss = -(torch.stack(logps) * (returns - self.baseline)).sum() \
                    - cfg.entropy * torch.stack(entropies).sum()
                self.opt.zero_grad()
                loss.backward()
                self.opt.step()
                episode += 1
        finally:
            env.close()

    def save(self, directory) -> None:
        directory = Path(directory)
        super().save(directory)  # agent.json: the agent's name and config
        torch.save({"policy": self.policy.state_dict(), "opt": self.opt.state_dict(),
                    "baseline": self.baseline}, directory / "reinforce.pt")

    def load(self, directory) -> None:
        directory = Path(directory)
        saved = json.loads((directory / "agent.json").read_text())
        if saved.get("config") != asdict(self.cfg):
            raise ValueError(f"{directory}: saved with config {saved.get('config')}, "
                             f"not {asdict(self.cfg)}")
        state = torch.load(directory / "reinforce.pt", weights_only=True)
        self.policy.load_state_dict(state["policy"])
        self.opt.load_state_dict(state["opt"])
        self.baseline = float(state["baseline"])
