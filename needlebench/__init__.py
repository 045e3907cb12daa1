"""needlebench: a benchmark for learning visuomotor policies for surgical needle picking.

Importing the package registers every task id with Gymnasium, so both
``gym.make("NeedlePick-v0")`` after ``import needlebench`` and
``gym.make("needlebench:NeedlePick-v0")`` work.
"""

from .tasks.registry import TASKS, register_all

__version__ = "0.1.0"

register_all()

__all__ = ["TASKS", "__version__"]
