"""The Pendubot lab: experiments of the NTUA lab exercise, of Block & Spong and of the
throwing paper, as commands (``python -m pendubot_gym.lab --help`` lists them):
``identify``, ``pd-study``, ``figure7``, ``throw-study``, ``phase-portrait``,
``randomized-balance``.
"""
