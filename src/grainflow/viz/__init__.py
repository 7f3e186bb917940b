"""Figures and animations of results.

- :mod:`~grainflow.viz.common`: the house style, the backend, atomic saving, frames, animation
  formats, the local coordinates of a georeferenced result;
- :mod:`~grainflow.viz.labels`: axis labels from the field table, units and Greek letters
  typeset, headings;
- :mod:`~grainflow.viz.animation`: every animation (1-D and 2-D), its GIF and MP4 writers;
- :mod:`~grainflow.viz.profiles`: 1-D profiles, the paper's figure layout, growth;
- :mod:`~grainflow.viz.relief`: one 2-D map drawn into a given ``Axes`` (elevation, hillshade,
  contours, the table's edge, walls, source, sections);
- :mod:`~grainflow.viz.maps`: 2-D maps with their sections, radial sections;
- :mod:`~grainflow.viz.studies`: the figures of the convergence and mass-versus-beta studies;
- :mod:`~grainflow.viz.compare`: the figure of several models on one scenario.
"""
