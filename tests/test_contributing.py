"""``docs/contributing.md``'s four recipes, followed with their code blocks as written."""

import dataclasses
import re
import shutil
import sys
import textwrap
import types
from pathlib import Path

import gymnasium as gym
import pytest

from needlebench.agents import AGENTS, build, registry, resolve
from needlebench.cli import main
from needlebench.protocols import specs
from needlebench.protocols.specs import PROTOCOLS, Protocol
from needlebench.tasks import needles
from needlebench.tasks import registry as tasks
from needlebench.tasks.needle_spec import make_needle

PAGE = Path(__file__).resolve().parents[1] / "docs" / "contributing.md"
TRAIN = Protocol(id="test-contributing", note="test-sized", train_steps=20, eval_every=20,
                 eval_episodes=1)


def block(path: str) -> str:
    """The page's code block titled ``path``, dedented."""
    found = re.findall(rf'```python title="{re.escape(path)}"\n(.*?)\n *```', PAGE.read_text(),
                       re.S)
    assert len(found) == 1, path
    return textwrap.dedent(found[0])


def assigned(path: str, name: str) -> object:
    """The value the block titled ``path`` assigns to ``name``."""
    namespace: dict = {}
    exec(block(path), namespace)
    return namespace[name]


def module(name: str, path: str, monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    """The block titled ``path`` run as module ``name`` (its relative imports as in place),
    in ``sys.modules`` until the test ends."""
    mod = types.ModuleType(name)
    mod.__package__ = name.rpartition(".")[0]
    monkeypatch.setitem(sys.modules, name, mod)
    exec(compile(block(path), path, "exec"), mod.__dict__)
    return mod


@pytest.fixture
def new_tasks():
    """TASKS and Gymnasium's registry as they were, after the test."""
    saved, registered = dict(tasks.TASKS), set(gym.registry)
    yield
    tasks.TASKS.clear()
    tasks.TASKS.update(saved)
    for task in set(gym.registry) - registered:
        del gym.registry[task]


def test_the_needle_recipe(monkeypatch, new_tasks, capsys):
    named = assigned("needlebench/tasks/needles.py", "NAMED")
    assert {k: v for k, v in named.items() if k != "tiny"} == needles.NAMED  # the page is current
    monkeypatch.setitem(needles.NAMED, "tiny", named["tiny"])
    assert make_needle("tiny").footprint[0] == pytest.approx(0.6 * make_needle("standard")
                                                             .footprint[0])
    table = tasks.task_table()
    assert table["NeedlePick-Tiny-Noise10-v1"] == {"needle": "tiny", "depth_noise": 0.1,
                                                   "version": 1}
    tasks.TASKS.update(table)
    tasks.register_all()
    assert main(["list"]) == 0 and "NeedlePick-Tiny-v1" in capsys.readouterr().out
    env = gym.make("NeedlePick-Tiny-v1")
    env.reset(seed=0)
    env.step(0)
    env.close()
    assert specs.get_protocol("paper-transfer").eval_tasks == specs.TRANSFER_TASKS
    assert "NeedlePick-Tiny-v0" not in specs.TRANSFER_TASKS


def test_the_task_kind_recipe(monkeypatch, new_tasks, tmp_path, capsys):
    kinds = assigned("needlebench/tasks/registry.py", "KINDS")
    assert {k: v for k, v in kinds.items() if k != "NeedlePickCentred"} == tasks.KINDS
    centred = module("needlebench.tasks.centred", "needlebench/tasks/centred.py", monkeypatch)
    monkeypatch.setitem(tasks.KINDS, "NeedlePickCentred", kinds["NeedlePickCentred"])
    tasks.TASKS.update(tasks.task_table())
    tasks.register_all()
    assert main(["list"]) == 0 and "NeedlePickCentred-Standard-v1" in capsys.readouterr().out
    env = gym.make("NeedlePickCentred-Small-Noise10-v1")
    assert isinstance(env.unwrapped, centred.NeedlePickCentredEnv)
    assert env.unwrapped.depth_noise == 0.1 and env.unwrapped.version.number == 1
    for seed in (0, 1):
        env.reset(seed=seed)
        assert env.unwrapped.scene.needle_pose()[0][:2] == pytest.approx((0.0, 0.0), abs=1e-3)
    env.close()
    monkeypatch.setitem(PROTOCOLS, TRAIN.id, TRAIN)
    assert main(["run", "--agent", "random", "--task", "NeedlePickCentred-Standard-v1",
                 "--protocol", TRAIN.id, "--out", str(tmp_path)]) == 0


@pytest.fixture
def sticky(monkeypatch):
    """The agent recipe's module, run in place of ``needlebench/agents/sticky.py``; its agents
    undeclared after."""
    yield module("needlebench.agents.sticky", "needlebench/agents/sticky.py", monkeypatch)
    for agent in ("sticky", "sticky-once"):
        AGENTS.pop(agent, None)


def test_the_agent_recipe(sticky, monkeypatch, tmp_path, capsys):
    package = tmp_path / "agents"  # the package's folder with the recipe's module added
    shutil.copytree(Path(registry.__file__).parent, package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    (package / "sticky.py").write_text(block("needlebench/agents/sticky.py"))
    found = registry.declaring(package, "needlebench.agents")
    assert sorted(found) == sorted((*registry.DECLARING, "needlebench.agents.sticky"))
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert f"{'sticky-once':34s} needlebench; baseline; presets: default, long" in out
    assert main(["list", "--agent", "sticky", "--preset", "long"]) == 0
    assert "repeat                   16" in capsys.readouterr().out
    run = resolve("sticky-once", "long", seed=2)
    agent = build(run)
    assert (agent.name, agent.cfg.repeat, agent.supervision) == ("sticky-once", 1, "none")
    assert AGENTS["sticky"].description.startswith("Uniform random actions, each held")
    monkeypatch.setitem(PROTOCOLS, TRAIN.id, TRAIN)
    assert main(["run", "--agent", "sticky", "--protocol", TRAIN.id, "--out", str(tmp_path)]) == 0


def test_the_protocol_recipe(monkeypatch, tmp_path, capsys):
    (protocol,) = eval(block("needlebench/protocols/specs.py"), vars(specs))
    assert isinstance(protocol, Protocol) and not protocol.trains
    monkeypatch.setitem(PROTOCOLS, protocol.id, protocol)
    assert main(["list"]) == 0
    assert f"{protocol.id:34s} {protocol.description}" in capsys.readouterr().out
    assert protocol.description == ("a trained checkpoint on the standard needle, 20 episodes: "
                                    "the standard needle at depth noise 0.1")
    monkeypatch.setitem(PROTOCOLS, TRAIN.id, TRAIN)
    out = str(tmp_path)
    assert main(["run", "--agent", "random", "--protocol", TRAIN.id, "--out", out]) == 0
    checkpoint = next(tmp_path.glob("*/checkpoint"))
    monkeypatch.setitem(PROTOCOLS, protocol.id, dataclasses.replace(protocol, eval_episodes=2))
    assert main(["eval", "--checkpoint", str(checkpoint), "--protocol", protocol.id,
                 "--out", out, "--workers", "1"]) == 0
    assert "NeedlePick-Standard-Noise10-v1" in capsys.readouterr().out
