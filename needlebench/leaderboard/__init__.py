"""The needlebench leaderboard: checked submissions, honest statistics, static pages.

Modules, each importing only those before it: ``stats`` (statistics), ``reported`` (the
paper's numbers), ``checks`` (what one file must pass), ``submissions`` (loading, submitting,
canonical names), ``cells`` (per-cell statistics), ``tables``, ``figures``, ``pages``
(``render`` and ``build``; templates in ``static/``), ``browser`` (headless Chromium) and
``cli`` (the ``needlebench leaderboard`` subcommands).
"""
