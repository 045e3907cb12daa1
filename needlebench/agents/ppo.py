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
from typing import Any, Mapping

import numpy as np

from ..atomic import atomic_path
from ..untrusted import MAX_JSON_BYTES, load_torch, loads
from .base import Agent, Callback, EnvFactory, check_checkpoint
from .run_config import RunConfig
from .spec import register_agent

CHECKPOINT = "ppo.pt"  # the policy, optimiser, counters and random state, as data
LEGACY = "ppo.zip"  # SB3's own save, written before: read as data by legacy_state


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


def supervision(config: Mapping[str, Any]) -> str:
    """What PPO with ``config`` learns from: the reward, or the state (privileged)."""
    return "privileged" if POLICIES.get(config.get("policy")) == "state" else "reward"


#: Observations by SB3 policy.
POLICIES = {"CnnPolicy": "dsa", "MlpPolicy": "state"}

PRESETS: dict[str, PPOConfig] = {
    "default": PPOConfig(),
    "tiny": PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=1),
}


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
        return supervision(self.cfg.to_dict())

    def _build(self, env=None) -> None:
        """SB3's PPO from this agent's config, on ``env`` or (to load into) on the spaces of
        this agent's observations, as SB3 would wrap them."""
        from stable_baselines3 import PPO

        p = {k: v for k, v in self.cfg.to_dict().items() if k not in ("policy", "n_envs")}
        self.model = PPO(self.cfg.policy, env, seed=self.seed, device=self.device, verbose=0,
                         _init_setup_model=env is not None, **p)
        if env is None:
            self.model.observation_space, self.model.action_space = self._spaces()
            self.model.n_envs = self.cfg.n_envs
            self.model._setup_model()

    def _spaces(self):
        from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
        from stable_baselines3.common.vec_env import VecTransposeImage

        from ..tasks.registry import DEFAULT_TASK
        from ..tasks.wrappers import make_env

        env = make_env(DEFAULT_TASK, self.obs_mode, self.h_clutch)
        space, actions = env.observation_space, env.action_space
        env.close()
        if is_image_space(space) and not is_image_space_channels_first(space):
            space = VecTransposeImage.transpose_space(space)
        return space, actions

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
        """``agent.json`` and ``ppo.pt``: the policy's and optimiser's state, SB3's counters and
        the random state (numpy's as plain numbers), all loadable as data."""
        import torch

        super().save(directory)
        if self.model is None:
            return
        policy = self.model.policy
        numpy_rng = np.random.get_state(legacy=False)
        numpy_rng["state"]["key"] = torch.from_numpy(numpy_rng["state"]["key"].astype(np.int64))
        state = {"policy": policy.state_dict(), "optimizer": policy.optimizer.state_dict(),
                 "num_timesteps": int(self.model.num_timesteps),
                 "n_updates": int(self.model._n_updates),
                 "torch_rng": torch.get_rng_state(), "numpy_rng": numpy_rng}
        with atomic_path(Path(directory) / CHECKPOINT) as tmp:
            torch.save(state, tmp)

    def load(self, directory: Path) -> None:
        """Rebuild the model from this agent's config and load ``ppo.pt`` as data (a checkpoint
        from before it, SB3's ``ppo.zip``, is read as data too: :func:`legacy_state`)."""
        import torch

        directory = Path(directory)
        check_checkpoint(directory, self.name)
        path = directory / CHECKPOINT
        if not path.is_file() and (directory / LEGACY).is_file():
            state, path = legacy_state(directory), directory / LEGACY
        else:
            state = load_torch(path, "cpu")
        self._build()
        try:
            policy = self.model.policy
            policy.load_state_dict(state["policy"])
            policy.optimizer.load_state_dict(state["optimizer"])
            self.model.num_timesteps = int(state["num_timesteps"])
            self.model._n_updates = int(state["n_updates"])
            if state.get("torch_rng") is not None:
                torch.set_rng_state(state["torch_rng"])
            if state.get("numpy_rng") is not None:
                numpy_rng = state["numpy_rng"]
                key = np.asarray(numpy_rng["state"]["key"], dtype=np.int64).astype(np.uint32)
                np.random.set_state({**numpy_rng, "state": {**numpy_rng["state"], "key": key}})
        except Exception as exc:  # a file of other shapes or keys: one clear line
            raise ValueError(f"cannot load {str(path)!r}: {type(exc).__name__}: {exc}") from None


def _build(run: RunConfig) -> PPOAgent:
    return PPOAgent(run.config, name=run.agent, seed=run.seed, preset=run.preset, device=run.device)


register_agent(name="ppo", build=_build, entry=f"{__name__}:PPOAgent", presets=PRESETS,
               default_preset="default", supervision=supervision,
               description="Stable-Baselines3 PPO on the DSA image, from the reward.")
register_agent(name="ppo-state", build=_build, entry=f"{__name__}:PPOAgent", presets=PRESETS,
               variant={"policy": "MlpPolicy"}, default_preset="default", supervision=supervision,
               description="Stable-Baselines3 PPO on the privileged state, from the reward.")


def legacy_state(directory: Path) -> dict:
    """The state of a checkpoint saved by SB3's ``PPO.save`` (``ppo.zip``, ``rng.pt``), read as
    data: the policy and optimiser from the zip's ``.pth`` members (weights only), the counters
    from its ``data`` JSON as plain numbers (no serialised entry is ever decoded), the random
    state from ``rng.pt`` (weights only, numpy arrays allowed)."""
    import zipfile

    path = directory / LEGACY
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if not {"data", "policy.pth", "policy.optimizer.pth"} <= names:
                raise ValueError("it lacks data, policy.pth or policy.optimizer.pth")
            with archive.open("data") as f:
                raw = f.read(MAX_JSON_BYTES + 1)
            state = {key: load_torch(archive.open(f"{key}.pth"), "cpu", name=f"{path}:{key}.pth")
                     for key in ("policy", "policy.optimizer")}
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise ValueError(f"cannot load {str(path)!r}: {exc}") from None
    if len(raw) > MAX_JSON_BYTES:
        raise ValueError(f"cannot load {str(path)!r}: its data is larger than {MAX_JSON_BYTES} bytes")
    try:
        data = loads(raw.decode("utf-8"), allow_nan=False)
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"cannot load {str(path)!r}: its data is {exc}") from None
    counters = {k: data.get(k) if isinstance(data, dict) else None
                for k in ("num_timesteps", "_n_updates")}
    if not all(type(v) is int for v in counters.values()):
        raise ValueError(f"cannot load {str(path)!r}: its data lacks plain num_timesteps and "
                         "_n_updates")
    rng = directory / "rng.pt"
    saved = load_torch(rng, "cpu", numpy_arrays=True) if rng.is_file() else {}
    numpy_rng = None
    if saved.get("numpy") is not None:  # np.random.get_state()'s tuple
        name, key, pos, has_gauss, gauss = saved["numpy"]
        numpy_rng = {"bit_generator": name, "state": {"key": key, "pos": pos},
                     "has_gauss": has_gauss, "gauss": gauss}
    return {"policy": state["policy"], "optimizer": state["policy.optimizer"],
            "num_timesteps": counters["num_timesteps"], "n_updates": counters["_n_updates"],
            "torch_rng": saved.get("torch"), "numpy_rng": numpy_rng}
