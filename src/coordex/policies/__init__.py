"""Policy models for the downstream tasks (rsl-rl models chosen by class_name)."""
