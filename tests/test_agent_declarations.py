"""Agents declared beside their class (``register_agent``): one declaration is the whole of it
(list, resolve, build, docs), and a run looks its agent up once."""

import subprocess
import sys
import textwrap
from dataclasses import dataclass

import pytest
from gen_docs import generate

from needlebench.agents import AGENTS, build, register_agent, registry, resolve
from needlebench.cli import main
from needlebench.protocols.specs import PROTOCOLS, Protocol
from needlebench.tasks.registry import task_id

TRAIN = Protocol(id="test-declared", note="test-sized", train_steps=20, eval_every=20,
                 eval_episodes=1)
EVAL = Protocol(id="test-declared-eval", eval_episodes=1, eval_tasks=(task_id("Standard"),))



@dataclass(frozen=True)
class Config:
    x: int = 0


TOY = '''
"""A toy agent, declared by its module alone."""

import dataclasses
from dataclasses import dataclass

from needlebench.agents import register_agent
from needlebench.agents.random import RandomAgent


@dataclass(frozen=True)
class ToyConfig:
    temperature: float = 1.0  # how hot it acts
    greedy: bool = False
    preset: str = "default"


class Toy(RandomAgent):
    name = "toy"

    def __init__(self, config: ToyConfig, seed: int = 0) -> None:
        super().__init__(seed)
        self.cfg = config

    def config(self) -> dict:
        return dataclasses.asdict(self.cfg)


register_agent(name="toy", build=lambda run: Toy(run.config, seed=run.seed),
               entry=f"{__name__}:Toy", description="A toy agent: uniform actions, declared "
               "in one place.", presets={"default": ToyConfig(), "hot": ToyConfig(
                   temperature=4.0, preset="hot")}, variant={"greedy": True})
'''


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy agent's module, imported (so declared); the declaration removed after."""
    (tmp_path / "toy_agent.py").write_text(textwrap.dedent(TOY))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "toy_agent", raising=False)
    __import__("toy_agent")
    yield AGENTS["toy"]
    AGENTS.pop("toy", None)
    sys.modules.pop("toy_agent", None)


def test_a_toy_agent_is_declared_by_its_declaration_alone(toy, capsys, monkeypatch):
    assert main(["list"]) == 0
    assert f"{'toy':34s} needlebench; baseline; presets: default, hot" in capsys.readouterr().out
    assert main(["list", "--agent", "toy", "--preset", "hot"]) == 0
    out = capsys.readouterr().out
    assert "toy (needlebench), preset hot: 2 settable with --set" in out and "4.0" in out
    run = resolve("toy", overrides={"temperature": "2"}, seed=3)
    agent = build(run)
    assert type(agent).__name__ == "Toy" and agent.cfg.temperature == 2.0 and agent.cfg.greedy
    assert (run.preset, run.overrides, toy.supervision({})) == ("default", {"temperature": 2.0},
                                                                "none")
    with pytest.raises(ValueError, match="'nope'"):
        resolve("toy", overrides={"nope": 1})
    pages, gen = generate(monkeypatch)
    assert "A toy agent: uniform actions, declared in one place." in pages["agents/toy.md"]
    assert "`greedy=True`" in pages["agents/toy.md"] and "how hot it acts" in pages["agents/toy.md"]
    assert "[`toy`](toy.md)" in gen["agents_index"]() and "agents/toy.md" in pages["SUMMARY.md"]
    assert gen["agent_page"]("toy", toy).rstrip() == pages["agents/toy.md"].rstrip()


def test_every_built_in_agent_is_declared_with_its_description():
    assert list(AGENTS) == ["bc", "dagger", "dreamerfd", "dreamerv2", "dreamerv2-no-demos",
                            "dreamerfd-no-bc", "dreamerfd-no-actor-grad", "dreamerfd-no-dsa",
                            "dreamerfd-no-clutch", "ppo", "ppo-state", "random", "scripted"]
    for name, spec in AGENTS.items():
        assert spec.name == name and spec.description and spec.entry.startswith("needlebench.")
    assert AGENTS["dreamerv2"].configs("paper").obs == "mixed"
    assert AGENTS["dagger"].supervision({}) == "expert" and AGENTS["bc"].supervision({}) == "demos"


@pytest.mark.parametrize("kwargs, message", [
    ({"name": "random"}, "agent 'random' is declared twice"),
    ({"name": "a:b"}, "bad agent name 'a:b'"),
    ({"description": " "}, "description must be a non-empty paragraph"),
    ({"entry": "nowhere"}, "entry 'nowhere' is not module:ClassName"),
    ({"supervision": "telepathy"}, "unknown supervision 'telepathy'"),
    ({"variant": {"x": 1}}, "needs presets"),
    ({"presets": {"p": object()}}, "preset 'p' is <object"),
    ({"presets": {"p": Config()}, "variant": {"nope": 1}},
     "variant {'nope': 1} on preset 'p'"),
    ({"presets": {"p": Config()}, "default_preset": "q"},
     "default_preset 'q' is not one of its presets"),
])
def test_a_bad_declaration_is_one_clear_line(kwargs, message):
    declared = dict(AGENTS)
    args = {"name": "toy2", "build": lambda run: None, "entry": "m:C", "description": "A toy.",
            **kwargs}
    with pytest.raises(ValueError, match=message.replace("{", r"\{").replace("(", r"\(")):
        register_agent(**args)
    assert AGENTS == declared


def test_listing_agents_imports_nothing_heavy():
    code = ("import sys; from needlebench.cli import main; main(['list']); "
            "main(['list', '--agent', 'bc']); "
            "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "False False"


@pytest.mark.parametrize("agent, preset", [("random", []), ("dreamerfd", ["--preset", "tiny"])])
def test_a_run_and_an_eval_look_their_agent_up_once(agent, preset, tmp_path, monkeypatch, capsys):
    for protocol in (TRAIN, EVAL):
        monkeypatch.setitem(PROTOCOLS, protocol.id, protocol)
    names, lookup = [], registry.lookup
    monkeypatch.setattr(registry, "lookup", lambda name: names.append(name) or lookup(name))
    out = str(tmp_path)
    assert main(["run", "--agent", agent, *preset, "--protocol", TRAIN.id, "--out", out]) == 0
    assert names == [agent]
    names.clear()
    checkpoint = next(tmp_path.glob("*/checkpoint"))
    assert main(["eval", "--checkpoint", str(checkpoint), "--protocol", EVAL.id, "--out", out,
                 "--workers", "1"]) == 0
    assert names == [agent], capsys.readouterr().err
