"""The algorithms' learning updates for a seed population (one module per loss family).

A learner is built from a :class:`~pdrl.train.components.Population` and the algorithm's
config (:func:`~pdrl.train.components.make_learner` picks the class through the registry
:mod:`pdrl.algorithms`). It owns what only its algorithm needs: the critics' optimiser and
the actor's, the target networks, the losses. Its per-member state round-trips through
:meth:`~pdrl.train.learners.base.Learner.state_dict` /
:meth:`~pdrl.train.learners.base.Learner.load_state_dict` for checkpoints.
"""
