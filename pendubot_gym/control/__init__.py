"""The reference controllers, each a policy with the stable-baselines3 ``predict`` contract
(:mod:`~pendubot_gym.control.policy`); :func:`~pendubot_gym.control.reference.reference_policy`
builds the paper's controller of an env."""
