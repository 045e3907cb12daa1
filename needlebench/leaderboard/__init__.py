"""The needlebench leaderboard: checked submissions, honest statistics, static pages.

``stats`` holds the statistics, ``build`` the submission checks and page generation (its
function ``build`` is not re-exported here, so that the module name stays importable), and
``cli`` the ``needlebench leaderboard`` subcommands.
"""
