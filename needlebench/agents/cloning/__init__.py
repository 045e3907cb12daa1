"""Cloners: behaviour cloning (``bc``) and DAgger (``dagger``) on the DSA image or the state.

:mod:`.config` holds the hyperparameters and presets, :mod:`.nets` the policy network and
augmentation, :mod:`.data` the labelled dataset and the labelled roll-out, :mod:`.agent` the
agent, :mod:`.spec` the declarations of ``bc`` and ``dagger``."""
