"""NumPy references of the compiled kernels: each model's step or tendency written array-wise,
independently of the compiled code, as the executable specification the kernels are tested
against. Imported by the tests and the benchmarks only, never by a run.

- :mod:`~grainflow.reference.continuum`: the 1-D tendencies of HK, modified and BCRE;
- :mod:`~grainflow.reference.plane`: the 2-D slope ``G``, exchange and tendencies;
- :mod:`~grainflow.reference.discrete`: the paper's discrete step in 1-D, 2-D, on a stencil;
- :mod:`~grainflow.reference.discrete_conservative`: the mass-conserving step.
"""
