"""The Pendubot lab: experiments of the NTUA lab exercise and of Block & Spong, as commands.

python -m pendubot_gym.lab identify   [...]   energy-based parameter identification
python -m pendubot_gym.lab pd-study   [...]   joint-1 PD tuning and gravity compensation
python -m pendubot_gym.lab figure7    [...]   gain-scheduled balancing along the manifold
"""
