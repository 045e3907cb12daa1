"""PPO baselines (Stable-Baselines3): ``ppo`` on the DSA image, ``ppo-state`` on the state.

SB3 counts steps across its vectorised environments; the callback below forwards every
environment step to the protocol's callback, so evaluations fall on exactly the protocol's
marks (``n_envs`` divides every mark), together with SB3's update losses and the mean return,
length and success of the episodes that just ended.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from .base import Agent, Callback, EnvFactory, check_checkpoint


@dataclass(frozen=True)
class PPOConfig:
    """SB3 PPO's hyperparameters; ``policy`` follows the observations (the variant)."""

    policy: str = "CnnPolicy"
    n_envs: int = 4
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    ent_coef: float = 0.01

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        for key in ("n_envs", "n_steps", "batch_size", "n_epochs"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key} must be at least 1, got {getattr(self, key)!r}")
        if not (self.learning_rate > 0 and 0 < self.gamma <= 1 and self.ent_coef >= 0):
            raise ValueError("need learning_rate > 0, 0 < gamma <= 1, ent_coef >= 0")

    def replace(self, **changes) -> "PPOConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


#: Observations by SB3 policy.
POLICIES = {"CnnPolicy": "dsa", "MlpPolicy": "state"}

PRESETS: dict[str, PPOConfig] = {
    "default": PPOConfig(),
    "tiny": PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=1),
}

#: Variants by agent name: overlays on a preset.
VARIANTS: dict[str, dict] = {"ppo": {}, "ppo-state": {"policy": "MlpPolicy"}}


class PPOAgent(Agent):
    def __init__(self, cfg: PPOConfig, name: str = "ppo", seed: int = 0,
                 preset: str = "default", device: str | None = None) -> None:
        super().__init__(seed)
        self.cfg, self.name, self.obs_mode, self.preset = cfg, name, POLICIES[cfg.policy], preset
        self.device = device or "auto"
        self.model = None

    def config(self) -> dict:
        return self.cfg.to_dict()

    @property
    def supervision(self) -> str:
        return "privileged" if self.obs_mode == "state" else "reward"

    def _build(self, env) -> None:
        from stable_baselines3 import PPO

        p = {k: v for k, v in self.cfg.to_dict().items() if k not in ("policy", "n_envs")}
        self.model = PPO(self.cfg.policy, env, seed=self.seed, device=self.device, verbose=0,
                         **p)

    def act(self, obs) -> int:
        action, _ = self.model.predict(obs, deterministic=True)
        return int(np.asarray(action).reshape(()))

    def train(self, make_env: EnvFactory, steps: int, callback: Callback, run_dir: Path,
              start_step: int = 0, demo_steps: int = 0) -> None:
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.vec_env import DummyVecEnv

        n = self.cfg.n_envs
        venv = DummyVecEnv([make_env] * n)
        # A resumed run cannot restore its environments mid-episode: it starts new episodes
        # from seeds of its own, never those of the run's start.
        venv.seed(int(np.random.SeedSequence([self.seed, start_step]).generate_state(1)[0])
                  if start_step else self.seed)
        if self.model is None:
            self._build(venv)
        else:
            self.model.set_env(venv)
        counted, returns, lengths, pending = [start_step], np.zeros(n), np.zeros(n, int), {}

        class Forward(BaseCallback):
            def _on_rollout_start(self) -> None:  # SB3's losses of the update just made
                log = self.model.logger
                pending.update({k: float(v) for k, v in log.name_to_value.items()
                                if k.startswith("train/")
                                and "tensorboard" not in log.name_to_excluded.get(k, ())})

            def _on_step(self) -> bool:
                returns[:] += self.locals["rewards"]
                lengths[:] += 1
                done = np.flatnonzero(self.locals["dones"])
                if done.size:  # episodes ending on the same vectorised step are averaged
                    infos = self.locals["infos"]
                    pending.update({
                        "episode/return": float(returns[done].mean()),
                        "episode/length": float(lengths[done].mean()),
                        "episode/success": float(np.mean([bool(infos[i].get("is_success"))
                                                          for i in done]))})
                    returns[done], lengths[done] = 0.0, 0
                end = min(start_step + self.model.num_timesteps - base, steps)
                while counted[0] < end:
                    counted[0] += 1
                    callback(counted[0], pending if counted[0] == end else None)
                pending.clear()
                return counted[0] < steps

        base = self.model.num_timesteps
        self.model.learn(total_timesteps=steps - start_step, callback=Forward(),
                         reset_num_timesteps=False, progress_bar=False)
        venv.close()

    def save(self, directory: Path) -> None:
        import torch

        super().save(directory)
        if self.model is not None:
            self.model.save(Path(directory) / "ppo.zip")
            with atomic_path(Path(directory) / "rng.pt") as tmp:  # SB3 saves no random state
                torch.save({"torch": torch.get_rng_state(), "numpy": np.random.get_state()}, tmp)

    def load(self, directory: Path) -> None:
        import torch
        from stable_baselines3 import PPO

        check_checkpoint(directory, self.name)
        path, rng = Path(directory) / "ppo.zip", Path(directory) / "rng.pt"
        try:
            self.model = PPO.load(path, device=self.device)
            state = torch.load(rng, weights_only=False) if rng.is_file() else None
        except Exception as exc:  # missing, truncated or foreign file: one clear line
            raise ValueError(f"cannot load {str(path)!r}: {type(exc).__name__}: {exc}") from None
        if state is not None:
            torch.set_rng_state(state["torch"])
            np.random.set_state(state["numpy"])
