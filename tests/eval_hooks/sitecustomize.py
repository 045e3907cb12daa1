"""Tests only: loaded at start-up by every Python process whose ``PYTHONPATH`` holds this
folder (``tests/test_parallel.py`` puts it there for the evaluation workers it spawns; the test
process itself started without it, so only the workers are hooked).

With ``$NEEDLEBENCH_TEST_EPISODE`` ``raise:<seed>`` an episode from that reset seed raises
``RuntimeError``; with ``die:<seed>`` its process kills itself (SIGKILL) there.
"""

import os

EPISODE_ENV = "NEEDLEBENCH_TEST_EPISODE"


def _install(how: str, seed: int) -> None:
    import signal

    from needlebench import rollout as module

    rollout = module.rollout

    def hooked(env, policy, episode_seed):
        if episode_seed == seed:
            if how == "die":
                os.kill(os.getpid(), signal.SIGKILL)
            raise RuntimeError(f"test hook: episode seed {seed} raises")
        return rollout(env, policy, episode_seed)

    module.rollout = hooked


if os.environ.get(EPISODE_ENV):
    _how, _seed = os.environ[EPISODE_ENV].split(":")
    _install(_how, int(_seed))
