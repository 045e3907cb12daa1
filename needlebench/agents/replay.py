"""Replay: whole episodes, sampled as fixed-length chunks of the episode stream.

Each step stores the observation, the action that *led to* it (``action``, 9 = idle, and
``is_first`` steps carry no action), the actions that were as good (``good``, a bit mask: a
demonstrator's tie set, else the action itself), the reward received on arriving, and the flags
``is_first`` / ``is_last`` / ``is_terminal``. A timeout sets ``is_last`` without
``is_terminal``. Chunks are sampled as DreamerV2's: an episode uniformly, then a chunk in it
(so short successful episodes weigh as much as long timeouts). Finished episodes are also
written to ``directory`` as ``.npz`` so a run can resume.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..tasks import dsa
from ..tasks.actions import IDLE
from ..tasks.fsm import FSMState
from ..untrusted import load_npz

KEYS = ("image", "scalars", "action", "good", "reward", "is_first", "is_last", "is_terminal")
N_SCALARS = 1 + len(FSMState)  # jaw closed, one-hot FSM state


def observation_arrays(obs, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(image uint8 64×64×3, scalars float32[5]) from a ``dsa`` or ``mixed`` observation."""
    if mode == "mixed":
        image, jaw, state = obs["image"], int(obs["gripper_state"]), int(obs["fsm_state"])
    else:  # the DSA image carries the scalars in its reserved rows
        image = obs
        jaw, state = dsa.read_scalars(obs)
    scalars = np.zeros(N_SCALARS, np.float32)
    scalars[0], scalars[1 + state] = jaw, 1.0
    return np.asarray(image, np.uint8), scalars


def action_mask(actions) -> int:
    """A bit per task action (bit a: action a), the ``good`` field of a step."""
    return sum(1 << int(a) for a in set(actions) if 0 <= a < IDLE)


def make_step(obs, mode: str, action: int, reward: float, first: bool = False,
              last: bool = False, terminal: bool = False, good: list[int] | None = None) -> dict:
    """One replay step: ``action`` is the executed action that led to ``obs`` (9 = idle);
    ``good`` the actions that were as good as it (a demonstrator's tie set; default: itself)."""
    image, scalars = observation_arrays(obs, mode)
    good = [action] if good is None or action == IDLE else good
    return {"image": image, "scalars": scalars, "action": np.int64(action),
            "good": np.int64(action_mask(good)),
            "reward": np.float32(reward), "is_first": bool(first), "is_last": bool(last),
            "is_terminal": bool(terminal)}


class Replay:
    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = Path(directory) if directory is not None else None
        self.episodes: list[dict[str, np.ndarray]] = []
        self._steps = 0
        self._current: list[dict] = []
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            for path in sorted(self.directory.glob("ep-*.npz")):
                self._append(load_npz(path, KEYS), save=False)  # arrays only, never pickles

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` episodes only, on disk too (a resumed run drops what it
        collected after its checkpoint)."""
        if n >= len(self.episodes):
            return
        if self.directory is not None:
            for path in sorted(self.directory.glob("ep-*.npz"))[n:]:
                path.unlink()
        self.episodes = self.episodes[:n]
        self._steps = sum(len(ep["reward"]) for ep in self.episodes)

    def __len__(self) -> int:
        return self._steps

    @property
    def n_episodes(self) -> int:
        return len(self.episodes)

    def add(self, step: dict) -> None:
        """Add one step; an ``is_last`` step finishes (and saves) the episode."""
        self._current.append(step)
        if step["is_last"]:
            episode = {k: np.asarray([s[k] for s in self._current]) for k in KEYS}
            self._current = []
            self._append(episode)

    def add_episode(self, episode: dict[str, np.ndarray], save: bool = True) -> None:
        self._append({k: np.asarray(episode[k]) for k in KEYS if k in episode}, save)

    def _append(self, episode: dict[str, np.ndarray], save: bool = True) -> None:
        n = len(episode["reward"])
        if "good" not in episode:  # saved before tie sets were stored: the action alone
            episode["good"] = np.asarray([action_mask([a]) for a in episode["action"]], np.int64)
        if not episode["is_first"][0] or not episode["is_last"][-1]:
            raise ValueError("an episode must start with is_first and end with is_last")
        if save and self.directory is not None:
            path = self.directory / f"ep-{len(self.episodes):06d}-{n}.npz"
            with atomic_path(path) as tmp:
                np.savez_compressed(tmp, **episode)
        self.episodes.append(episode)
        self._steps += n

    def sample(self, batch: int, length: int, rng: np.random.Generator,
               also: "Replay | None" = None) -> dict[str, np.ndarray]:
        """``batch`` chunks of ``length`` steps, as DreamerV2 samples them: an episode picked
        uniformly (from this replay and ``also``'s episodes), then a chunk inside it, with
        ``is_first`` set at the chunk's start (the model starts from a blank state there). An
        episode shorter than the rest of the chunk is taken whole and the chunk goes on with
        another one."""
        episodes = self.episodes + (also.episodes if also is not None else [])
        total = len(self) + (len(also) if also is not None else 0)
        if total < length:
            raise ValueError(f"replay holds {total} steps, fewer than one chunk of {length}")
        out = {k: [] for k in KEYS}
        for _ in range(batch):
            parts = {k: [] for k in KEYS}
            need = length
            while need:
                episode = episodes[int(rng.integers(len(episodes)))]
                n = len(episode["reward"])
                take = min(need, n)
                begin = int(rng.integers(n - take + 1))
                for k in KEYS:
                    parts[k].append(episode[k][begin:begin + take])
                parts["is_first"][-1] = parts["is_first"][-1].copy()
                parts["is_first"][-1][0] = True
                need -= take
            for k in KEYS:
                out[k].append(np.concatenate(parts[k]))
        return {k: np.stack(v) for k, v in out.items()}
