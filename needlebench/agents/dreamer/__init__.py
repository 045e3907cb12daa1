"""DreamerV2 / DreamerfD in PyTorch: ``nets`` (networks, the optimiser step), ``rssm``,
``world_model`` (``WorldModel``), ``behavior`` (``ActorCritic``), ``agent`` (``Dreamer``: both,
the replays and the env loop), ``config`` (presets), ``spec`` (the
agents' declarations: DreamerfD and its variants)."""
