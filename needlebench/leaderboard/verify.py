"""Replay a results file's episodes from its checkpoint: ``needlebench leaderboard verify``.

The checkpoint must be the one the file names (its :mod:`digest
<needlebench.protocols.digest>`; a file written before results carried one names none, and
only the replay ties it to the checkpoint: its record says so with ``"checkpoint": null``), or
the acting weights shipped for it (:mod:`.shipped`, found by that digest when no checkpoint is
given; the replay ties them to the file).
The agent is rebuilt from the checkpoint alone and replays K of the file's episodes at the
checkpoint's step (a training run keeps its last mark's checkpoint),
drawn by a stream seeded by the file's SHA-256, spread over its tasks. Success and length must
be equal, the return within :data:`RETURN_TOLERANCE`. When every one matches and the file is a
submission of the leaderboard, a record of what was replayed, and where, is written to
``<dir>/verifications/<submission name>``; a mismatch names the episode and writes nothing.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_atomic
from ..protocols.digest import checkpoint_digest
from ..protocols.environment import environment
from .checks import check_bytes, read_capped
from .origins import origin_problems
from .shipped import CHECKPOINTS, acting_of, find
from .submissions import SUBMISSIONS, canonical_name
from .verified import RECORD_SCHEMA, RETURN_TOLERANCE, VERIFICATIONS


class Mismatch(ValueError):
    """A replay that disagrees with the file, or a checkpoint that is not the file's."""


@dataclass(frozen=True)
class Verified:
    """What :func:`verify` replayed: the episodes, and the record written (None: none)."""

    episodes: list[dict]
    record: Path | None


def draw(data: dict, sha256: str, step: int, k: int) -> list[dict]:
    """Up to ``k`` episodes (``task``, ``seed`` and the file's outcome) of the evaluations at
    ``step``, taken in turn from each task in an order seeded by ``sha256``."""
    rng = np.random.default_rng(int(sha256[:16], 16))
    pools = []
    for ev in data["evaluations"]:
        if ev["step"] == step:
            episodes = sorted(ev["episodes"], key=lambda e: e["seed"])
            pools.append([dict(e, task=ev["task"]) for e in rng.permutation(episodes).tolist()])
    picked = []
    while len(picked) < k and any(pools):
        picked += [pool.pop(0) for pool in pools if pool][:k - len(picked)]
    return picked


def _read(file: Path) -> tuple[dict, str]:
    try:
        raw = read_capped(file)
    except OSError as exc:
        raise ValueError(f"cannot read {str(file)!r}: {exc.strerror or exc}") from None
    data, found = check_bytes(raw)
    if found or (found := origin_problems(data, required=False)):
        raise ValueError(f"{file.name}: {found[0]}")
    return data, hashlib.sha256(raw).hexdigest()


def _same(file: dict, replay: dict) -> bool:
    return (file["success"] == replay["success"] and file["length"] == replay["length"]
            and abs(file["return"] - replay["return"]) <= RETURN_TOLERANCE)


def _outcome(e: dict) -> str:
    return f"success={e['success']}, return={e['return']}, length={e['length']}"


def _rebuild(data: dict, checkpoint: Path, device: str | None, trust_code: bool):
    """(the agent to replay, its checkpoint's step, the code replayed or None). An outside
    agent's installed code is checked against the file's origin before any of it is imported."""
    from ..agents.installed import check_installed, same_package
    from ..agents.outside import outside_origin, source_digest
    from ..agents.registry import from_checkpoint, resolve, spec_of
    from ..agents.run_config import RUN_RECORD, read_run_record
    from ..protocols.guard import checked_load

    origin = outside_origin(data["agent"])
    if origin is None:
        return from_checkpoint(checkpoint, device=device), read_run_record(checkpoint)["step"], None
    if not trust_code:
        raise ValueError(f"agent {data['agent']['name']!r} is outside code ({origin['entry']}, "
                         f"{origin['distribution'] or 'no distribution'} "
                         f"{origin['version'] or ''}): replaying it imports and runs that code; "
                         "pass --trust-code if you trust it")
    a = data["agent"]
    code = check_installed(origin, a["name"])
    record = read_run_record(checkpoint) if (checkpoint / RUN_RECORD).is_file() else None
    if record is not None and not same_package(record.get("entry") or record["agent"],
                                               origin["entry"]):
        raise ValueError(f"checkpoint {str(checkpoint)!r} holds agent "
                         f"{record.get('entry') or record['agent']!r}, not the file's "
                         f"{origin['entry']}")
    run = resolve(origin["entry"], a["preset"] if a["preset"] != "default" else None,
                  a.get("overrides") or None, seed=data["seeds"]["train"], task=data["task"]["id"],
                  protocol="external", device=device)
    spec = spec_of(run)
    if source_digest(spec.cls) != code["source_sha256"]:  # imported from elsewhere than found
        raise ValueError(f"agent {a['name']!r}: the code imported for {origin['entry']} is not "
                         "the code installed at the file's source digest")
    if record is not None:
        step = record["step"]
        agent = from_checkpoint(checkpoint, device=device, trust_code=True)
    else:
        step = max(ev["step"] for ev in data["evaluations"])
        agent = checked_load(spec.build(run), checkpoint)
    return agent, step, code


def _checkpoint_for(data: dict, file: Path, checkpoint: str | os.PathLike | None,
                    dir: str | os.PathLike) -> tuple[Path, dict]:
    """(the checkpoint to replay, its digest): the one given, else the one shipped in ``dir``
    for the file's recorded digest; :class:`Mismatch` when it is neither the file's nor cut
    from it."""
    recorded = data.get("checkpoint")
    if checkpoint is None:
        if recorded is None:
            raise ValueError(f"{file.name} records no checkpoint digest: give --checkpoint")
        found = find(dir, recorded)
        if found is None:
            raise ValueError(f"no checkpoint shipped in {str(Path(dir) / CHECKPOINTS)!r} for "
                             f"{file.name}'s digest {recorded['sha256'][:16]}…: give --checkpoint")
        checkpoint = found
    checkpoint = Path(checkpoint)
    digest = checkpoint_digest(checkpoint)
    if recorded is not None and digest != recorded and acting_of(checkpoint) != recorded:
        raise Mismatch(f"checkpoint {str(checkpoint)!r} has digest {digest['sha256'][:16]}… "
                       f"({digest['files']} files); {file.name} names "
                       f"{recorded['sha256'][:16]}… ({recorded['files']} files): not the "
                       "checkpoint it evaluated, nor shipped for it")
    return checkpoint, digest


def verify(file: str | os.PathLike, checkpoint: str | os.PathLike | None = None,
           episodes: int = 10,
           dir: str | os.PathLike = "leaderboard", device: str | None = None,
           trust_code: bool = False, workers: int | None = 1,
           threads: int | None = None) -> Verified:
    """Replay ``episodes`` of ``file``'s episodes from ``checkpoint`` (None: the one shipped
    in ``dir`` for the file's digest; see the module), in
    ``workers`` processes with ``threads`` torch threads each, as ``needlebench eval`` plays
    them (:mod:`~needlebench.protocols.parallel`; one worker: this process).

    An outside agent is rebuilt only with ``trust_code`` (that runs its code) and only from
    the code at the source digest its file records.
    :class:`Mismatch` for a checkpoint that is not the file's or an episode that replays
    otherwise; :class:`ValueError` for a file or checkpoint that cannot be read.
    """
    import torch

    from ..agents.run_config import RUN_RECORD
    from ..protocols.checks import check_device
    from ..protocols.parallel import check_workers, play

    file = Path(file)
    if not file.is_file():
        raise ValueError(f"{str(file)!r} is not a results file")
    if episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {episodes}")
    check_device(device)
    data, sha = _read(file)
    checkpoint, digest = _checkpoint_for(data, file, checkpoint, dir)
    agent, step, code = _rebuild(data, checkpoint, device, trust_code)
    picked = draw(data, sha, step, episodes)
    if not picked:
        raise Mismatch(f"{file.name} has no evaluation at step {step}, its checkpoint's")
    tasks = list(dict.fromkeys(e["task"] for e in picked))
    picked.sort(key=lambda e: tasks.index(e["task"]))  # by task: one environment each
    episodes = [(e["task"], e["seed"]) for e in picked]
    # Workers rebuild from the run record; weights without one replay here.
    workers = check_workers(workers, len(episodes)) if (checkpoint / RUN_RECORD).is_file() else 1
    replayed = []
    for w, g in zip(picked, play(agent, checkpoint, episodes, workers, device, threads)):
        if not _same(w, g):
            raise Mismatch(f"{file.name}: {w['task']} episode seed {w['seed']} at step {step}: "
                           f"the file has {_outcome(w)}, the replay {_outcome(g)}")
        replayed.append(dict(g, task=w["task"]))
    name = canonical_name(data, sha)
    if not (Path(dir) / SUBMISSIONS / name).is_file():
        return Verified(replayed, None)
    record = {"schema_version": RECORD_SCHEMA, "submission": name, "results_sha256": sha,
              "checkpoint": data.get("checkpoint"), "replayed_from": digest, "step": step,
              "replayed": len(replayed), "matched": len(replayed),
              "return_tolerance": RETURN_TOLERANCE, **({"code": code} if code else {}),
              "episodes": [{k: e[k] for k in ("task", "seed", "success", "return", "length")}
                           for e in replayed],
              "device": str(getattr(agent, "device", "cpu")),
              "threads": torch.get_num_threads() if workers == 1 else threads or 1,
              "workers": workers, **_machine(),
              "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    folder = Path(dir) / VERIFICATIONS
    folder.mkdir(exist_ok=True)
    path = write_atomic(folder / name, json.dumps(record, indent=1) + "\n")
    return Verified(replayed, path)


def _machine() -> dict:
    """:func:`~needlebench.protocols.environment.environment`, with the simulator's versions."""
    from importlib.metadata import version

    env = environment()
    env["versions"].update({name: version(name) for name in ("numpy", "gymnasium", "pybullet")},
                           platform=platform.platform())
    return env
