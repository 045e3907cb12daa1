"""The cloners' labelled data: every visited step with the demonstrator's action.

Steps are kept as one stream in the order they were visited (``first`` marks an episode's
start), so a step's history (earlier frames, the previous executed action) is the steps before
it in its episode. Each step also keeps the simulator's gripper–needle offset
(:func:`~needlebench.agents.scripted.offset`), the auxiliary target of ``aux``; files saved
before it existed load with it unknown (NaN).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...atomic import atomic_path
from ...tasks.actions import IDLE
from ...untrusted import load_npz
from ..collector import executed
from ..replay import action_mask
from ..scripted import OFFSET_FIELDS

KEYS = ("obs", "first", "prev", "label", "good", "aux")
REQUIRED = KEYS[:-1]
N_AUX = len(OFFSET_FIELDS)


class Labelled:
    """A growing stream of labelled steps (observation, previous executed action, label)."""

    def __init__(self) -> None:
        self._parts: dict[str, list[np.ndarray]] = {k: [] for k in KEYS}
        self._arrays: dict[str, np.ndarray] | None = None
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def add(self, obs: np.ndarray, first: bool, prev: int, label: int, good: list[int],
            aux: np.ndarray) -> None:
        values = (np.asarray(obs), first, prev, label, action_mask(good),
                  np.asarray(aux, np.float32))
        for key, value in zip(KEYS, values):
            self._parts[key].append(np.asarray(value)[None])
        self._arrays, self._n = None, self._n + 1

    def arrays(self) -> dict[str, np.ndarray]:
        if self._arrays is None:
            self._arrays = {k: np.concatenate(v) for k, v in self._parts.items()}
            self._parts = {k: [a] for k, a in self._arrays.items()}
        return self._arrays

    def history(self, index: np.ndarray, frames: int) -> np.ndarray:
        """(len(index), frames) stream indices: each step, then the steps before it in its
        episode, newest first (the episode's first step repeated before its start)."""
        first = self.arrays()["first"]
        out = [index]
        for _ in range(1, frames):
            back = out[-1]
            out.append(np.where(first[back], back, back - 1))
        return np.stack(out, axis=1)

    def sample(self, batch: int, frames: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch`` steps drawn uniformly, with their ``frames`` observations."""
        a = self.arrays()
        index = rng.integers(self._n, size=batch)
        return {"obs": a["obs"][self.history(index, frames)],
                **{k: a[k][index] for k in ("prev", "label", "good", "aux")}}

    def save(self, path: Path) -> None:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **(self.arrays() if self._n else {}))

    @classmethod
    def load(cls, path: Path) -> "Labelled":
        data, saved = cls(), load_npz(path)  # arrays only, never pickles
        if saved:
            missing = [k for k in REQUIRED if k not in saved]
            if missing:
                raise ValueError(f"cannot load {str(path)!r}: it lacks {', '.join(missing)}")
            n = len(saved["label"])
            aux = saved["aux"] if "aux" in saved else np.full((n, N_AUX), np.nan, np.float32)
            if any(len(saved[k]) != n for k in REQUIRED) or aux.shape != (n, N_AUX):
                raise ValueError(f"cannot load {str(path)!r}: its arrays disagree in length")
            data._parts = {**{k: [saved[k]] for k in REQUIRED}, "aux": [aux]}
            data._n = n
        return data


def labelled_episode(env, expert, data: Labelled, seed: int, policy=None, beta: float = 1.0,
                     rng: np.random.Generator | None = None, sets: bool = False,
                     max_steps: int | None = None, on_step=None) -> int:
    """Run one episode from ``reset(seed=seed)``, adding every visited step to ``data`` with
    the demonstrator's (``expert``'s) action as its label.

    The executed action is the demonstrator's with probability ``beta`` (from ``rng``), else
    ``policy``'s (``policy.observe(obs, prev)`` then ``policy.choose()``; None: always the
    demonstrator's). ``on_step(result)`` runs after every step, with the episode's return,
    length and success on its last step (else None); ``max_steps`` cuts the episode short.
    Returns its length."""
    obs, info = env.reset(seed=seed)
    expert.bind(env)
    if policy is not None:
        policy.reset()
    prev, total, length, done = IDLE, 0.0, 0, False
    while not done and (max_steps is None or length < max_steps):
        label = expert.act()
        data.add(obs, length == 0, prev, label, expert.equally_good() if sets else [label],
                 expert.offset())
        action = label
        if policy is not None:
            policy.observe(obs, prev)
            if beta < 1 and rng.random() >= beta:
                action = policy.choose()
        obs, reward, terminated, truncated, info = env.step(action)
        prev = executed(action, info)
        total, length, done = total + float(reward), length + 1, terminated or truncated
        if on_step is not None:
            on_step({"return": total, "length": length, "success": bool(info["is_success"])}
                    if done else None)
    return length


def label_demonstrations(env, expert, data: Labelled, steps: int, seed: int,
                         sets: bool = False) -> int:
    """Add demonstrator episodes from reset seeds ``seed``, ``seed + 1``, ... to ``data`` until
    it holds at least ``steps`` steps; returns how many episodes that took."""
    episodes = 0
    while len(data) < steps:
        labelled_episode(env, expert, data, seed + episodes, sets=sets)
        episodes += 1
    return episodes
