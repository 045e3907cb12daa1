"""needlebench: a benchmark for learning visuomotor policies for surgical needle picking.

Importing the package registers every task id with Gymnasium, so both
``gym.make("NeedlePick-v0")`` after ``import needlebench`` and
``gym.make("needlebench:NeedlePick-v0")`` work.
"""

from .tasks.registry import TASKS, register_all
from .version import __version__

register_all()


def evaluate(policy, protocol: str, **kwargs):
    """Evaluate any callable ``policy(obs) -> int`` under an evaluation protocol into a
    results file; returns its path (:func:`needlebench.protocols.external.evaluate_policy`:
    ``task``, ``obs_mode``, ``h_clutch``, ``name``, ``supervision``, ``seed``, ``out``)."""
    from .protocols.external import evaluate_policy

    return evaluate_policy(policy, protocol, **kwargs)


__all__ = ["TASKS", "__version__", "evaluate"]
