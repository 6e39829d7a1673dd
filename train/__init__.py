"""Training entry points on stable-baselines3: ``python -m train --env ID --algo sac``.

Modules, in the order a run uses them:

* :mod:`train.config`: the run keys (:class:`~train.config.RunConfig`, a typed,
  checked dataclass), the algorithm's keys, and :func:`~train.config.load_config`,
  which reads ``baselines/hyperparams/<algo>.yml`` into one configuration (its
  value checks are :mod:`pendubot_gym.checks`'s);
* :mod:`train.shaping`: the training-only wrappers (starts, reward shaping, the
  privileged teacher's observation);
* :mod:`train.make_env`: a run's training and evaluation envs, and its VecEnv;
* :mod:`train.monitor`: the Monitor logs of the training envs across resumes;
* :mod:`train.actor`: surgery on the actor (a zero residual, a held actor);
* :mod:`train.eval_records`: ``evaluations.json`` and the row that picks the best model;
* :mod:`train.callbacks`: the callback that keeps a run's schedule;
* :mod:`train.checkpoints`: a run's checkpoints, each written as one unit;
* :mod:`train.lock`: the lock that keeps one run at a time in a run folder;
* :mod:`train.run`: :class:`~train.run.Run`, a run in its folder (record, build,
  callbacks, learn, finish; checkpoints and resume).

Commands (``python -m train <command> --help``): the training run itself
(:mod:`train.__main__`), ``ship`` (:mod:`train.ship`: a run's model into the models
folder) and ``distill`` (:mod:`train.distill`: a privileged residual teacher
distilled into a student by DAgger).
"""
