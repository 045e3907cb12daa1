"""DreamerV2 / DreamerfD in PyTorch: ``nets`` (networks), ``rssm``, ``replay``, ``agent``
(losses and the training step), ``config`` (presets)."""
