"""The protocols page's table (``PROTOCOLS``) and the results schema's fields
(``needlebench/protocols/results.schema.json``)."""

from __future__ import annotations

import json
from pathlib import Path

from needlebench.protocols.specs import PROTOCOLS

from .markdown import md_table

SCHEMA = Path(__file__).resolve().parents[2] / "needlebench/protocols/results.schema.json"


def protocols_table() -> str:
    rows = []
    for p in PROTOCOLS.values():
        rows.append([f"`{p.id}`", p.description, f"{p.train_steps:,}" if p.trains else "—",
                     f"{p.eval_every:,}" if p.trains else "—", p.eval_episodes,
                     f"{p.demo_steps:,}" if p.demo_steps else "—",
                     ", ".join(f"`{t.removesuffix('-v0')}`" for t in p.eval_tasks)
                     + " (in the training task's version)" if p.eval_tasks
                     else "the training task",
                     f"`{p.preset}`" if p.preset else "—"])
    return md_table(["protocol", "what", "train steps", "evaluate every", "episodes",
                     "demo steps", "evaluated on", "preset"], rows)


def schema_text() -> str:
    schema = json.loads(SCHEMA.read_text())

    def walk(node: dict, path: str, required: bool, rows: list) -> None:
        kind = node.get("type", "")
        kind = "/".join(kind) if isinstance(kind, list) else kind
        if "enum" in node:
            kind += " of " + ", ".join(f"`{v}`" for v in node["enum"])
        if "const" in node:
            kind += f" = `{node['const']}`"
        if path:
            rows.append([f"`{path}`", kind, "yes" if required else "", node.get("description", "")])
        for key, child in node.get("properties", {}).items():
            walk(child, f"{path}.{key}" if path else key, key in node.get("required", []), rows)
        items = node.get("items")
        if isinstance(items, dict):
            walk(items, f"{path}[]", True, rows)

    rows: list = []
    walk(schema, "", True, rows)
    defs = schema.get("$defs") or schema.get("definitions") or {}
    for name, node in defs.items():
        walk(node, f"$defs.{name}", True, rows)
    return (md_table(["field", "type", "required", "description"], rows)
            + "\n\n??? note \"The schema itself\"\n\n    ```json\n"
            + "\n".join("    " + line for line in json.dumps(schema, indent=2).splitlines())
            + "\n    ```")
