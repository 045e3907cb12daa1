import importlib.util
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from needlebench.agents import make_agent
from needlebench.agents.demos import collect_demos
from needlebench.agents.dreamer.agent import Dreamer
from needlebench.agents.dreamer.behavior import bc_loss, lambda_return
from needlebench.agents.dreamer.config import PRESETS
from needlebench.agents.dreamer.nets import scale_image
from needlebench.agents.dreamer.rssm import (
    LayerNormGRUCell,
    categorical_kl,
    kl_balance,
    straight_through_sample,
)
from needlebench.agents.replay import Replay, make_step
from needlebench.tasks.actions import IDLE
from needlebench.tasks.wrappers import VirtualClutch


def test_lambda_return_by_hand():
    r = torch.tensor([1.0, 0.0, 2.0])
    v = torch.tensor([0.5, 1.0, 2.0, 4.0])
    d = torch.tensor([0.9, 0.9, 0.5])
    lam = 0.5
    # Backwards: R2 = 2 + .5·4 = 4; R1 = 0 + .9(.5·2 + .5·4) = 2.7; R0 = 1 + .9(.5·1 + .5·2.7)
    expected = torch.tensor([1 + 0.9 * (0.5 * 1.0 + 0.5 * 2.7), 2.7, 4.0])
    torch.testing.assert_close(lambda_return(r, v, d, lam), expected)
    # λ = 1 is the discounted Monte-Carlo return bootstrapped at the end.
    assert float(lambda_return(r, v, d, 1.0)[0]) == pytest.approx(1 + 0.9 * (0 + 0.9 * (2 + 0.5 * 4)))


def test_kl_balance_against_the_analytic_value():
    post = torch.tensor([[[0.0, 1.0]]], requires_grad=True)
    prior = torch.tensor([[[1.0, 0.0]]], requires_grad=True)
    p, q = post.softmax(-1).detach(), prior.softmax(-1).detach()
    analytic = (p * (p.log() - q.log())).sum()
    torch.testing.assert_close(categorical_kl(post, prior).sum(), analytic)
    loss = kl_balance(post, prior, 0.8).sum()
    torch.testing.assert_close(loss, analytic)  # the value is the KL; only gradients are split
    loss.backward()
    g_post, g_prior = post.grad.clone(), prior.grad.clone()
    post.grad, prior.grad = None, None
    categorical_kl(post, prior).sum().backward()
    torch.testing.assert_close(g_post, 0.2 * post.grad)
    torch.testing.assert_close(g_prior, 0.8 * prior.grad)
    free = kl_balance(post.detach(), prior.detach(), 0.8, free=10.0)
    assert float(free) == pytest.approx(10.0)


def test_straight_through_sample_is_one_hot_with_gradients():
    logits = torch.randn(64, 4, 5, requires_grad=True)
    sample = straight_through_sample(logits)
    assert torch.allclose(sample.detach().sum(-1), torch.ones(64, 4))
    values = sample.detach()
    assert torch.all((values.abs() < 1e-6) | ((values - 1).abs() < 1e-6))
    (sample * torch.arange(5.0)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_gru_reset_gate_multiplies_the_whole_candidate():
    cell = LayerNormGRUCell(3, 4)
    x, h = torch.randn(2, 3), torch.randn(2, 4)
    parts = cell.norm(cell.linear(torch.cat([x, h], -1)))
    reset, cand, update = parts.split(4, -1)
    u = torch.sigmoid(update - 1)
    expected = u * torch.tanh(torch.sigmoid(reset) * cand) + (1 - u) * h
    torch.testing.assert_close(cell(x, h), expected)


def _episode(n, terminal, start_value):
    obs = [np.full((64, 64, 3), start_value + i, np.uint8) for i in range(n + 1)]
    steps = [make_step(obs[0], "dsa", IDLE, 0.0, first=True)]
    for i in range(1, n + 1):
        last = i == n
        steps.append(make_step(obs[i], "dsa", i % 9, -0.001, last=last, terminal=last and terminal))
    return steps


def test_replay_samples_episodes_uniformly_then_a_chunk(tmp_path):
    replay = Replay(tmp_path)
    for step in _episode(3, terminal=True, start_value=10) + _episode(20, terminal=False,
                                                                      start_value=100):
        replay.add(step)
    assert len(replay) == 4 + 21 and replay.n_episodes == 2
    rng = np.random.default_rng(0)
    batch = replay.sample(400, 10, rng)
    assert batch["image"].shape == (400, 10, 64, 64, 3)
    value = batch["image"][:, :, 0, 0, 0].astype(int)
    assert batch["is_first"][:, 0].all()  # every chunk starts from a blank state
    for i in range(400):
        for f in np.flatnonzero(batch["is_first"][i])[1:]:  # later starts follow an end
            assert batch["is_last"][i, f - 1]
        steps = np.diff(value[i])  # consecutive steps inside an episode, else a new start
        assert np.all((steps == 1) | batch["is_first"][i, 1:])
        # The short successful episode is terminal; the timeout is last but not terminal.
        for j in np.flatnonzero(batch["is_last"][i]):
            assert batch["is_terminal"][i, j] == (value[i, j] == 13)
    # Episodes weigh alike: the 4-step episode starts about half the chunks (uniform steps
    # would give it 4 in 25), and it is always taken whole.
    short = value[:, 0] < 100
    assert 0.4 < short.mean() < 0.6
    assert np.all(value[short, :4] == np.arange(10, 14))
    again = Replay(tmp_path)  # episodes were saved to disk
    assert len(again) == len(replay)
    np.testing.assert_array_equal(again.episodes[1]["image"], replay.episodes[1]["image"])
    with pytest.raises(ValueError, match="fewer than one chunk"):
        Replay().sample(1, 10, rng)


def test_bc_targets_are_the_next_stored_action():
    agent = Dreamer(PRESETS["tiny"])
    steps = _episode(6, terminal=True, start_value=0)
    replay = Replay()
    for s in steps:
        replay.add(s)
    data = agent._batch(replay)
    target = data["action_index"][:, 1:]
    # The action that follows observation t is stored with observation t + 1.
    raw = replay.episodes[0]["action"]
    assert raw[0] == IDLE and list(raw[1:]) == [1, 2, 3, 4, 5, 6]
    # An actor that puts all mass on the action encoded in its input: feed it the action
    # stored at t + 1 and BC is perfect; feed it the action stored at t and BC is bad.
    nxt = torch.nn.functional.one_hot(data["action_index"].roll(-1, 1).clamp(max=8), 9).float()
    cur = torch.nn.functional.one_hot(data["action_index"].clamp(max=8), 9).float()
    assert float(bc_loss(nxt[:, :-1] * 50.0, data)) < 1e-6
    assert float(bc_loss(cur[:, :-1] * 50.0, data)) > 10.0
    # Skipping the first two posteriors ignores what the actor says there.
    wrong_start = nxt.clone()
    wrong_start[:, :2] = cur[:, :2]
    assert float(bc_loss(wrong_start[:, :-1] * 50.0, data)) > 1.0
    assert float(bc_loss(wrong_start[:, :-1] * 50.0, data, skip=2)) < 1e-6
    assert target.shape[1] == data["action_index"].shape[1] - 1


@pytest.fixture(scope="module")
def tiny_demos(tmp_path_factory):
    def make():
        return VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)
    return collect_demos(make, 1500, tmp_path_factory.mktemp("demos"), "dsa", seed=5)


def test_world_model_loss_falls_on_a_fixed_batch(tiny_demos):
    agent = Dreamer(PRESETS["tiny"], seed=1)
    data = agent._batch(tiny_demos)
    first = None
    for _ in range(60):
        _, metrics = agent.wm.train_step({"demo": data})
        first = first if first is not None else float(metrics["model_loss"])
    assert float(metrics["model_loss"]) < 0.5 * first


def _bc_accuracy(demos, updates):
    """Held-out action accuracy of BC alone (no REINFORCE, no entropy) after ``updates``."""
    cfg = PRESETS["tiny"].replace(batch=16, length=10, reinforce=0.0, entropy=0.0, lr_actor=1e-3,
                                  lr_model=1e-3, cnn_depth=8, deter=64, stoch=8, classes=8,
                                  units=64)
    agent = Dreamer(cfg, seed=0)
    held_out, train = Replay(), Replay()
    for i, ep in enumerate(demos.episodes):
        (held_out if i % 5 == 0 else train).add_episode(ep, save=False)
    for _ in range(updates):
        agent.update(Replay(), train)
    correct = total = 0
    for ep in held_out.episodes:
        e = {k: torch.as_tensor(v)[None] for k, v in ep.items()}
        first = e["is_first"].float()
        action = torch.nn.functional.one_hot(e["action"].long(), 10).float()
        with torch.no_grad():
            embed = agent.wm.embed(scale_image(e["image"]), e["scalars"].float())
            post, _ = agent.wm.rssm.observe(embed, action * (1 - first).unsqueeze(-1), first)
            pred = agent.actor(agent.wm.rssm.feat(post)).argmax(-1)[0, :-1]
        target = e["action"][0, 1:]
        valid = target < 9
        correct += int((pred[valid] == target[valid]).sum())
        total += int(valid.sum())
    counts = np.bincount(np.concatenate([ep["action"][1:] for ep in held_out.episodes]), minlength=10)
    return correct / total, counts[:9].max() / counts[:9].sum()


def test_bc_learns_demo_actions(tiny_demos):
    # The demonstrator's actions are spread over x, y, yaw and z (majority class ≈ 0.2 here):
    # 200 updates of a tiny model clone well above it (0.39 measured).
    accuracy, majority = _bc_accuracy(tiny_demos, 200)
    assert accuracy >= 0.3 and accuracy >= 1.5 * majority


def test_checkpoint_round_trip_gives_identical_actions(tmp_path):
    env = VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)
    a = make_agent("dreamerfd", preset="tiny", seed=3)
    a.save(tmp_path)
    b = make_agent("dreamerfd", preset="tiny", seed=99)
    b.load(tmp_path)
    for agent in (a, b):
        agent.reset()
    obs, _ = env.reset(seed=0)
    for _ in range(15):
        x, y = a.act(obs), b.act(obs)
        assert x == y
        obs, *_ = env.step(x)
    with pytest.raises(ValueError, match="another config"):
        make_agent("dreamerfd", preset="small").load(tmp_path)
    with pytest.raises(ValueError, match="not 'dreamerv2'"):
        make_agent("dreamerv2", preset="tiny").load(tmp_path)
    env.close()


def test_killed_run_resumes_from_its_checkpoint_with_its_replay(tmp_path, monkeypatch):
    from needlebench.protocols.runner import train
    from needlebench.protocols.specs import PROTOCOLS, Protocol

    spec = Protocol(id="test-resume", note="test-sized", train_steps=240, eval_every=120,
                    eval_episodes=1, demo_steps=30)
    monkeypatch.setitem(PROTOCOLS, spec.id, spec)
    update, made = Dreamer.update, []

    def killed(self, *args):  # Ctrl-C in the update at step 180, after the mark at 120
        if len(made) == 18:
            raise KeyboardInterrupt
        made.append(1)
        return update(self, *args)

    monkeypatch.setattr(Dreamer, "update", killed)
    with pytest.raises(SystemExit, match="checkpoint at step 120"):
        train("dreamerfd", "NeedlePick-Standard-v0", spec, 0, tmp_path, preset="tiny")
    run = next(p for p in tmp_path.iterdir() if p.is_dir())
    # The checkpoint's replay (the episodes finished by step 120) and the demonstrations.
    kept = torch.load(run / "checkpoint" / "model.pt", weights_only=True)["replay_episodes"]
    replay_files = sorted(run.glob("replay/ep-*.npz"))
    assert 0 < kept <= len(replay_files)
    before = {p.relative_to(run): p.read_bytes()
              for p in [*replay_files[:kept], *run.glob("demos/ep-*.npz")]}
    assert {p.parts[0] for p in before} == {"replay", "demos"}

    calls = []

    def counted(self, *args):
        calls.append(self.ac.updates)  # critic steps so far: two per `authors` call
        return update(self, *args)

    monkeypatch.setattr(Dreamer, "update", counted)
    data = json.loads(train("dreamerfd", "NeedlePick-Standard-v0", spec, 0, tmp_path,
                            preset="tiny").read_text())
    assert [e["step"] for e in data["evaluations"]] == [120, 240]
    # 2 pretraining updates at step 10, then 1 every 10 steps: the rerun made only the 12 of
    # steps 130-240, starting from the 13 (26 critic steps) restored with the checkpoint.
    assert calls == list(range(26, 50, 2))
    after = {p.relative_to(run) for p in run.glob("*/ep-*.npz")}
    assert set(before) < after  # kept and added to, not collected again; the episodes after
    # the checkpoint were dropped, so the run learnt from no more steps than it counts
    assert all((run / p).read_bytes() == b for p, b in before.items())
    if importlib.util.find_spec("tensorboard"):  # steps logged twice are purged on resume
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        steps = [e.step for e in EventAccumulator(str(run / "tb")).Reload()
                 .Scalars("train/model_loss")]
        assert steps == sorted(set(steps)) and steps[-1] == 240


def test_evaluation_samples_are_reproducible_and_leave_training_rng_alone():
    env = VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)

    def episode(agent):
        agent.reset()
        obs, _ = env.reset(seed=5)
        actions = []
        for _ in range(30):
            actions.append(agent.act(obs))
            obs, *_ = env.step(actions[-1])
        return actions

    def sampling(seed):
        agent = make_agent("dreamerfd", preset="tiny", seed=seed)
        agent.cfg = agent.cfg.replace(eval_sample=True)
        return agent

    first = episode(sampling(1))
    agent = sampling(1)
    state = torch.get_rng_state()
    assert episode(agent) == first
    assert torch.equal(torch.get_rng_state(), state)
    assert episode(agent) == first  # keyed by the episode, not by how many came before
    assert episode(sampling(2)) != first  # another agent seed draws other samples
    mean = make_agent("dreamerfd", preset="tiny", seed=1)
    mean.cfg = mean.cfg.replace(eval_state_mean=True)
    assert episode(mean) == episode(mean)
    env.close()


def test_evaluation_is_greedy_by_default():
    """The authors evaluate with the actor's mode: every action is the argmax of the logits."""
    agent = make_agent("dreamerfd", preset="tiny", seed=3)
    assert not agent.cfg.eval_sample and not agent.cfg.eval_state_mean
    env = VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)
    logits = []
    agent.actor.register_forward_hook(lambda m, i, out: logits.append(out.detach()))
    agent.reset()
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        action = agent.act(obs)
        assert action == int(logits[-1].argmax(-1))
        obs, *_ = env.step(action)
    env.close()


@pytest.mark.parametrize("name, check", [
    ("dreamerv2", lambda c: c.demos and c.demos_in_replay and c.bc == 0 and c.obs == "mixed"
     and c.h_clutch == 6),
    ("dreamerv2-no-demos", lambda c: not c.demos and c.bc == 0 and c.obs == "mixed"),
    ("dreamerfd-no-bc", lambda c: c.bc == 0 and c.demos),
    ("dreamerfd-no-actor-grad", lambda c: c.reinforce == 0 and c.bc == 1),
    ("dreamerfd-no-dsa", lambda c: c.obs == "mixed" and c.demos),
    ("dreamerfd-no-clutch", lambda c: c.h_clutch == 0),
])
def test_variants(name, check):
    agent = make_agent(name, preset="tiny")
    assert check(agent.cfg) and agent.name == name


def test_dreamerv2_mixed_update_runs(tiny_demos):
    agent = make_agent("dreamerv2", preset="tiny")
    env = gym.make("NeedlePick-v0", obs_mode="mixed")
    replay = Replay()
    obs, _ = env.reset(seed=0)
    replay.add(make_step(obs, "mixed", IDLE, 0.0, first=True))
    for t in range(12):
        obs, r, te, tr, _ = env.step(agent.act(obs))
        replay.add(make_step(obs, "mixed", 0, r, last=t == 11, terminal=False))
    metrics = agent.update(replay, None)
    assert np.isfinite(metrics["model_loss"]) and "bc_loss" not in metrics
    env.close()


def test_minari_dataset_opens_recovers_its_env_and_replays(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    from needlebench.agents.demos import export_minari

    def make():
        return VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)

    replay = collect_demos(make, 50, tmp_path / "demos", "dsa", seed=5)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    export_minari(replay, "needlebench/test-dsa-v0")
    dataset = minari.load_dataset("needlebench/test-dsa-v0")  # where a Minari user looks
    assert dataset.total_episodes == replay.n_episodes >= 2
    env = dataset.recover_environment()
    assert env.h_clutch == 6 and env.unwrapped.obs_mode == "dsa"
    assert env.action_space == dataset.action_space == gym.spaces.Discrete(9)
    dataset.set_seed(0)
    (episode,) = dataset.sample_episodes(1)
    seed = next(iter(dataset.storage.get_episode_metadata([episode.id])))["seed"]
    np.testing.assert_array_equal(episode.observations, replay.episodes[episode.id]["image"])
    clutch = episode.infos["clutch_engaged"]
    assert clutch[1:7].all() and not clutch[7:].any()
    assert (episode.actions < 9).all()  # the demonstrator's actions, on clutch steps too
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in episode.actions:
        obs, reward, *_ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
    np.testing.assert_array_equal(np.stack(observations), episode.observations)
    np.testing.assert_array_equal(rewards, episode.rewards)
    env.close()


def test_bc_on_tie_sets_accepts_any_equally_good_action(tmp_path):
    def make():
        return VirtualClutch(gym.make("NeedlePick-v0", obs_mode="dsa"), 6)

    demos = collect_demos(make, 60, tmp_path / "sets", "dsa", seed=5, sets=True)
    for ep in demos.episodes:  # every demonstrator action lies in its own set
        acted = ep["action"] < IDLE
        assert np.all((ep["good"][acted] >> ep["action"][acted]) & 1)
        assert np.all(ep["good"][~acted] == 0)
    assert any(bin(int(g)).count("1") >= 2 for ep in demos.episodes for g in ep["good"])
    with pytest.raises(ValueError, match="with tie sets"):
        collect_demos(make, 60, tmp_path / "sets", "dsa", seed=5)
    agent = Dreamer(PRESETS["tiny"].replace(length=10))
    data = agent._batch(demos)
    # An actor that always picks the highest-numbered equally good action: exact on the sets,
    # wrong wherever that is not the demonstrator's own choice.
    bits = (data["good"][..., None] >> torch.arange(9)) & 1
    other = (bits * torch.arange(1, 10)).argmax(-1).roll(-1, 1)
    logits = torch.nn.functional.one_hot(other, 9).float()[:, :-1] * 50.0
    assert float(bc_loss(logits, data, sets=True)) < 1e-6
    assert float(bc_loss(logits, data)) > 1.0
