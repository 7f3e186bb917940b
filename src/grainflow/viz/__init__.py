"""Figures and animations of results.

- :mod:`~grainflow.viz.common`: the backend, atomic saving, frames, headings, animation writers;
- :mod:`~grainflow.viz.profiles`: 1-D profiles, the paper's figure layout, growth, animations;
- :mod:`~grainflow.viz.maps`: 2-D shaded maps, sections, animations;
- :mod:`~grainflow.viz.studies`: the figures of the convergence and mass-versus-beta studies;
- :mod:`~grainflow.viz.compare`: the figure of several models on one scenario.
"""
