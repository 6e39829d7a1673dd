"""What is computed rather than controlled: zero dynamics, controllability, energy-based
identification, and the papers' numbers recomputed (one module per task: balance, throw,
pivot)."""
