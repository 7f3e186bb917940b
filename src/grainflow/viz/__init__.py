"""Figures and animations of results.

- :mod:`~grainflow.viz.common`: the backend, atomic saving, frames, headings, animation formats;
- :mod:`~grainflow.viz.animation`: every animation (1-D and 2-D), its GIF and MP4 writers;
- :mod:`~grainflow.viz.profiles`: 1-D profiles, the paper's figure layout, growth;
- :mod:`~grainflow.viz.maps`: 2-D shaded maps, sections;
- :mod:`~grainflow.viz.studies`: the figures of the convergence and mass-versus-beta studies;
- :mod:`~grainflow.viz.compare`: the figure of several models on one scenario.
"""
