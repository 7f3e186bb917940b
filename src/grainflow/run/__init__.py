"""Running a scenario: the one accept/reject loop, the :class:`Simulation` that drives it, its
observers, and the files a run writes.

- :mod:`~grainflow.run.stepping`: the loop (:class:`Stepper`, :func:`evolve`), its state and
  control;
- :mod:`~grainflow.run.simulation`: :class:`Simulation` (``step``, ``proceed``, ``run``) and
  :func:`simulate`, the one-call API;
- :mod:`~grainflow.run.observers`: frames, checkpoints, the signal stop, progress;
- :mod:`~grainflow.run.checkpoint`: the checkpoint file;
- :mod:`~grainflow.run.outputs`: existing results, one writer at a time, resuming.
"""
