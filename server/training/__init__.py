"""Training jobs the server runs as commands: `retrain` (a task policy from a dataset version)."""
