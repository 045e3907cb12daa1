"""The task cards: one page per needle family, and the task index's table.

Every page is read off the code: the ids and their ``gym.make`` kwargs
(``needlebench.tasks.registry.TASKS``), the needle tables in the ``needles`` / ``heldout``
docstrings, the spaces, the ``state`` fields (``actions.STATE_FIELDS``), the FSM's success
rule, the constructor's defaults and the ``NeedlePickEnv`` docstring's sections; pictures and
the animation from ``docs/render_images.py``.
"""

from __future__ import annotations

import inspect

from needlebench.tasks import fsm, heldout, needles
from needlebench.tasks.actions import STATE_FIELDS
from needlebench.tasks.needle_pick import NeedlePickEnv
from needlebench.tasks.registry import TASKS

from .markdown import code, doc_sections, md_table, rst_table

ENV_DOC = doc_sections(NeedlePickEnv)
NEEDLE_TEXT = {**rst_table(needles.__doc__), **rst_table(heldout.__doc__)}
NEEDLE_TEXT["random"] = ("a new procedural needle every episode, drawn uniformly: "
                         + "; ".join(f"`{k}` " + (" or ".join(v) if isinstance(v[0], str)
                                                  else f"{v[0]:g}–{v[1]:g}")
                                     for k, v in needles.RANDOM_RANGES.items())
                         + " (`needles.RANDOM_RANGES`)")
FAMILIES: dict[str, list[str]] = {}
for _task, _kwargs in TASKS.items():
    FAMILIES.setdefault(_kwargs["needle"], []).append(_task)
#: The constructor's arguments and defaults (``gym.make(id, **kwargs)`` overrides them).
DEFAULTS = {name: p.default for name, p in inspect.signature(NeedlePickEnv).parameters.items()}
IMAGES = "../images/tasks/"


def space_text(obs_mode: str) -> str:
    """The observation space at the default ``image_size``, without Box bounds arrays."""
    from gymnasium import spaces

    from needlebench.tasks.arguments import observation_space

    def text(space) -> str:
        if isinstance(space, spaces.Dict):
            return "Dict(" + ", ".join(f"{k}: {text(v)}" for k, v in space.spaces.items()) + ")"
        if isinstance(space, spaces.Box) and (space.low.min() != space.low.max()
                                              or space.high.min() != space.high.max()):
            return f"Box({space.shape}, {space.dtype})"
        return str(space)

    return f"`{text(observation_space(obs_mode, DEFAULTS['image_size']))}`"


def state_table() -> str:
    """The ``state`` observation's fields, in order, with their bounds."""
    return md_table(["index", "field", "low", "high"],
                    [[i, f"`{name}`", low, high]
                     for i, (name, (low, high)) in enumerate(STATE_FIELDS.items())])


def family_title(needle: str) -> str:
    return needle.replace("heldout-", "held-out ").capitalize()


def main_id(ids: list[str]) -> str:
    """The newest version's noise-free id of a family."""
    return next(t for t in reversed(ids)
                if not t.startswith("NeedlePick-v") and not TASKS[t].get("depth_noise"))


def arguments_table(ids: list[str]) -> str:
    """Each constructor argument: its default, and what this family's ids set it to."""
    rows = []
    for name, default in DEFAULTS.items():
        set_to = sorted({TASKS[t].get(name, default) for t in ids}, key=repr)
        rows.append([f"`{name}`", code(default),
                     ", ".join(code(v) for v in set_to) if name in
                     {k for t in ids for k in TASKS[t]} else "the default"])
    return md_table(["argument", "default", "this family's ids"], rows)


def randomisation(needle: str) -> str:
    shape = ("The needle's shape is drawn anew at every reset (below: `needles.RANDOM_RANGES`)."
             if needle == "random" else "The needle's shape is fixed; only its pose is drawn.")
    return f"{ENV_DOC['Starting State']}\n\n{shape} Depth noise, on the ids that set " \
           "`depth_noise`, comes from its own random stream."


def task_page(needle: str, ids: list[str]) -> str:
    main = main_id(ids)
    rows = [[f"`{t}`", ", ".join(f"`{k}={v!r}`" for k, v in TASKS[t].items())] for t in ids]
    spaces = [[f"`{m}`", space_text(m)] for m in ("state", "rgbd", "dsa", "mixed")]
    held = needle.startswith("heldout-")
    lines = [
        f"# {family_title(needle)} needle", "",
        f"![the scripted demonstrator on {main}, seed 0]({IMAGES}{needle}.gif)", "",
        "## Description", "", ENV_DOC["Description"], "",
        f"**Needle** (`needle={needle!r}`): {NEEDLE_TEXT.get(needle, '(no description)')}.", "",
        ("Held out: no training task and no `random` draw produces this family; it is one of "
         "the `family-transfer` protocol's evaluation tasks." if held else ""), "",
        "## Task ids and their arguments", "",
        md_table(["id", "`gym.make` kwargs it registers"], rows), "",
        "```python",
        "import gymnasium as gym",
        "import needlebench  # registers the ids",
        "",
        f'env = gym.make("{main}", obs_mode="dsa")',
        f'env = gym.make("NeedlePick-v1", needle="{needle}", depth_noise=0.1)  # the same needle',
        "```", "",
        "Every argument can be passed to `gym.make` on top of the id's:", "",
        arguments_table(ids), "", ENV_DOC["Arguments"], "",
        "## Randomisation", "", randomisation(needle), "",
        "## Success", "",
        f"The needle grasped and lifted at least {fsm.LIFT_SUCCESS_MM:g} mm "
        "(`fsm.LIFT_SUCCESS_MM`): reward +1, `terminated`, `info[\"is_success\"]`.", "",
        "## Action space", "", ENV_DOC["Action Space"], "",
        "## Observation spaces", "",
        md_table(["obs_mode", f"observation space (image_size {DEFAULTS['image_size']})"],
                 spaces), "",
        ENV_DOC["Observation Space"], "",
        "### The `state` fields", "",
        "In this order (`needlebench.tasks.actions.STATE_FIELDS`); each value is clipped to its "
        "bounds (millimetres where the name says `_mm`).", "",
        state_table(), "",
        "## Rewards and episode end", "", ENV_DOC["Rewards"], "", ENV_DOC["Episode End"], "",
        "## Pictures", "",
        f"The animation above and these key frames are the scripted demonstrator's episode on "
        f"`{main}`, seed 0 (`python docs/render_images.py`).", "",
        f"![camera]({IMAGES}{needle}-camera.png)", "",
        f"![RGB, depth and the three DSA channels]({IMAGES}{needle}-dsa.png)", "",
        "## Version history", "", ENV_DOC["Version History"], "",
    ]
    return "\n".join(lines)


def tasks_index() -> str:
    rows = [[f"[{family_title(n)}]({n}.md)", ", ".join(f"`{t}`" for t in ids),
             NEEDLE_TEXT.get(n, "")] for n, ids in FAMILIES.items()]
    return md_table(["needle family", "ids", "needle"], rows)
