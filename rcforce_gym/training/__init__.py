"""Training SB3 agents on the presets: the run resolved once (:mod:`rcforce_gym.training.config`) and
executed (:mod:`rcforce_gym.training.run`); the command line (:mod:`rcforce_gym.training.cli`)."""
