import os

import pytest

os.environ.setdefault("NEEDLEBENCH_CACHE", os.path.join(os.path.dirname(__file__), "..", ".cache"))


def run_episode(env, policy, seed):
    """Roll out ``policy(obs) -> action``; returns (observations, rewards, infos)."""
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return observations, rewards, infos


@pytest.fixture
def make_env():
    import gymnasium as gym

    import needlebench  # noqa: F401

    envs = []

    def factory(task="NeedlePick-v0", **kwargs):
        env = gym.make(task, **kwargs)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()


def killed_at(train, step):
    """``Agent.train`` that raises KeyboardInterrupt at the callback of ``step`` (a kill)."""
    def killed(self, make_env, steps, callback, run_dir, start_step=0, demo_steps=0):
        def cb(t, scalars=None):
            if t == step:
                raise KeyboardInterrupt
            return callback(t, scalars)
        return train(self, make_env, steps, cb, run_dir, start_step, demo_steps)
    return killed
