"""Many runs: the Dask runner, parameter sweeps, the paper's studies, model comparisons, and the
"run these models, write their files and figures" workflow of the command line.

- :mod:`~grainflow.many.runner`: :func:`run_many`, each run one Dask task;
- :mod:`~grainflow.many.cluster`: connecting to a Dask cluster, or starting a local one;
- :mod:`~grainflow.many.sweeps`: sweep files and their index;
- :mod:`~grainflow.many.studies`: convergence and mass-versus-beta studies;
- :mod:`~grainflow.many.compare`: several models on one scenario;
- :mod:`~grainflow.many.workflows`: run models, write their results and figures.
"""
