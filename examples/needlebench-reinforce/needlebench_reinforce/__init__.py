"""An example needlebench plugin (see ``docs/your-agent.md``)."""

from .agent import Reinforce

__all__ = ["Reinforce"]
