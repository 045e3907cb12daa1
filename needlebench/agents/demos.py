"""Demonstrations: scripted-demonstrator episodes for DreamerfD's permanent demo replay.

Episodes are recorded through the same environment factory the agent trains in (same
observations, same Virtual Clutch) by the training loop's :class:`~.collector.Collector`, as
replay steps (see :mod:`needlebench.agents.replay`),
and stored losslessly as ``.npz`` episodes. Beside them, ``demos.json`` records what the replay
does not hold: the env's spec, each episode's reset seed and the demonstrator's own actions
(the replay keeps the executed ones, 9 = idle where the clutch held). :func:`export_minari` writes
them as a Minari dataset for other offline-RL tools (``pip install 'needlebench[minari]'``).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import gymnasium as gym
import numpy as np

from ..atomic import write_atomic
from ..tasks.actions import IDLE
from ..untrusted import read_json
from .collector import Collector
from .replay import Replay
from .scripted import ScriptedAgent

RECORD = "demos.json"


def _load_record(directory: Path, n_episodes: int) -> dict:
    path = directory / RECORD
    record = read_json(path) if path.exists() else {"env_spec": None, "episodes": []}
    # Episodes saved before their record (an interruption, or an older version) have none.
    episodes = record["episodes"][:n_episodes]
    record["episodes"] = episodes + [None] * (n_episodes - len(episodes))
    return record


def collect_demos(make_env: Callable[[], gym.Env], steps: int, directory: str | os.PathLike,
                  obs_mode: str, seed: int = 10_000, sets: bool = False) -> Replay:
    """A replay with at least ``steps`` demonstration steps (reused from ``directory``);
    ``sets`` also stores each step's equally good actions (the replay's ``good``; about 10 ms
    a step)."""
    directory = Path(directory)
    replay = Replay(directory)
    record = _load_record(directory, replay.n_episodes)
    if replay.n_episodes and record.get("sets", False) != sets:
        raise ValueError(f"the demonstrations in {str(directory)!r} were collected "
                         f"{'without' if sets else 'with'} tie sets; use another directory")
    if len(replay) >= steps:
        return replay
    record["sets"] = sets
    env = make_env()
    spec = env.spec.to_json() if env.spec is not None else None
    if record["env_spec"] is not None and record["env_spec"] != spec:
        raise ValueError(f"the demonstrations in {str(directory)!r} were collected on another "
                         f"env ({record['env_spec']}); use another directory")
    record["env_spec"] = spec
    agent, collector = ScriptedAgent(env), Collector(env, obs_mode, replay)
    while len(replay) < steps:
        episode_seed = seed + replay.n_episodes
        collector.reset(episode_seed)
        actions, done = [], False
        while not done:
            action = agent.act()
            good = agent.equally_good() if sets else None
            _, _, terminated, truncated, _ = collector.step(action, good)
            done = terminated or truncated
            actions.append(int(action))
        record["episodes"].append({"seed": episode_seed, "actions": actions})
        write_atomic(directory / RECORD, json.dumps(record))
    collector.close()
    return replay


@contextmanager
def _minari_root(path: Path) -> Iterator[None]:
    """Point Minari at ``path`` for the block (it reads only ``MINARI_DATASETS_PATH``)."""
    saved = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = saved


def _observations(ep: dict[str, np.ndarray], obs_mode: str):
    if obs_mode == "dsa":
        return ep["image"]
    if obs_mode == "mixed":
        return {"image": ep["image"], "gripper_state": ep["scalars"][:, 0].astype(np.int64),
                "fsm_state": ep["scalars"][:, 1:].argmax(axis=1).astype(np.int64)}
    raise ValueError(f"demonstrations in obs_mode {obs_mode!r} cannot be exported")


def export_minari(replay: Replay, dataset_id: str, root: str | os.PathLike | None = None) -> Path:
    """Write the demonstrations of ``replay`` (from :func:`collect_demos`) as a Minari dataset.

    It goes to Minari's own root (``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``) unless
    ``root`` is given, so ``minari.load_dataset(dataset_id)`` opens it. It records the env the
    data came from (task, kwargs and Virtual Clutch): ``dataset.recover_environment()`` rebuilds
    it, and the dataset's spaces are that env's (actions ``Discrete(9)``). Each episode carries
    its reset seed; its actions are the demonstrator's, also on clutch steps (marked by
    ``infos["clutch_engaged"]``, where the clutch carried out idle instead), so stepping them
    from ``reset(seed=episode.seed)`` in the recovered env reproduces the observations. Images
    are stored losslessly. Returns the dataset's directory.
    """
    import minari
    from gymnasium.envs.registration import EnvSpec
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces
    from minari.storage import get_dataset_path

    if replay.directory is None:
        raise ValueError("export_minari needs a replay read from its directory (collect_demos)")
    record = _load_record(replay.directory, replay.n_episodes)
    missing = [i for i, e in enumerate(record["episodes"]) if e is None]
    if record["env_spec"] is None or missing:
        raise ValueError(f"the demonstrations in {str(replay.directory)!r} lack their env spec "
                         f"or episode seeds (episodes {missing[:5]}); collect them again")
    spec = EnvSpec.from_json(record["env_spec"])
    buffers = []
    for i, (ep, rec) in enumerate(zip(replay.episodes, record["episodes"])):
        clutch = ep["action"] == IDLE
        clutch[0] = bool(clutch[1:2].any())  # the reset info: is the first step clutched?
        buffers.append(EpisodeBuffer(
            id=i, seed=rec["seed"], observations=_observations(ep, spec.kwargs.get("obs_mode")),
            actions=np.asarray(rec["actions"], dtype=np.int64),
            # The replay keeps float32 rewards; the task's (1, -0.1, -0.01, -0.001) round back.
            rewards=np.round(ep["reward"][1:].astype(np.float64), 6),
            terminations=ep["is_terminal"][1:],
            truncations=ep["is_last"][1:] & ~ep["is_terminal"][1:],
            infos={"clutch_engaged": clutch}))
    final = Path(root) if root is not None else get_dataset_path()
    final.mkdir(parents=True, exist_ok=True)
    if (final / dataset_id).exists():
        raise ValueError(f"Minari dataset {dataset_id!r} already exists in {str(final)!r}")
    # Built in a scratch root beside the final one, then moved in: never half-written.
    with tempfile.TemporaryDirectory(dir=final, prefix=".export-") as scratch:
        with _minari_root(Path(scratch)), warnings.catch_warnings():
            warnings.filterwarnings("ignore", r"`\w+` is set to None", UserWarning)  # metadata
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=spec, algorithm_name="needlebench scripted demonstrator",
                description=f"Scripted demonstrations on {spec.id} ({spec.kwargs}); "
                            "infos['clutch_engaged'] marks the Virtual Clutch's steps.",
                jpeg_encoding=False)
        with _minari_root(final):
            namespace = parse_dataset_id(dataset_id)[0]
            if namespace is not None and namespace not in list_local_namespaces():
                create_namespace(namespace)
        (final / dataset_id).parent.mkdir(parents=True, exist_ok=True)
        os.replace(Path(scratch) / dataset_id, final / dataset_id)
    return final / dataset_id
