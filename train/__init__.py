"""Training entry points on stable-baselines3: ``python -m train --env ID --algo sac``."""
