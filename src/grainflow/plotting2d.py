"""The former home of the 2-D figures, kept for code written against it: they now live in
:mod:`grainflow.viz.maps`."""

from __future__ import annotations

from grainflow.viz.maps import animate_maps, is_2d, plot_maps, plot_sections, section_heights

__all__ = ["animate_maps", "is_2d", "plot_maps", "plot_sections", "section_heights"]
