"""The former home of the model comparison, kept for code written against it: it now lives in
:mod:`grainflow.many.compare` (its figure in :mod:`grainflow.viz.compare`)."""

from __future__ import annotations

from grainflow.many.compare import (
    check_runnable,
    compare,
    comparison_rows,
    parse_models,
    plot_comparison,
)

__all__ = ["check_runnable", "compare", "comparison_rows", "parse_models", "plot_comparison"]
