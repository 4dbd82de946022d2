"""Training SB3 agents on the presets: the configuration (:mod:`training.config`) and the run (:mod:`training.run`)."""
