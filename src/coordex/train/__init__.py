"""Training glue: PPO settings, config overrides, checkpoints and the runner."""
