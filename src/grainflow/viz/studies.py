"""The figures of the studies (:mod:`grainflow.many.studies`): the convergence of a series of
meshes or steps, and the mass change against beta."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.viz.common import agg, save_figure, styled
from grainflow.viz.labels import typeset

__all__ = ["plot_convergence", "plot_mass_vs_beta"]


@styled
def plot_convergence(studies: Sequence[Any], path: str | Path) -> Path:
    """Log-log plot of the errors against the reference (solid) and of the differences between
    consecutive members (dashed), one panel per layer, with a first-order slope."""
    plt = agg()
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.9), squeeze=False, layout="constrained")
    parameter = studies[0].parameter if studies else "n"
    for j, layer in enumerate(("u", "v")):
        ax = axes[0, j]
        for c, st in enumerate(studies):
            for rows, style in ((st.ref_rows, "-"), (st.rows, "--")):
                h = np.array([r.coarse for r in rows], dtype=float)
                for norm, marker in (("sup", "o"), ("l1", "s")):
                    e = np.array([getattr(r, f"{norm}_{layer}") for r in rows])
                    ok = e > 0
                    if ok.any():
                        ax.plot(h[ok], e[ok], style + marker, color=f"C{c}", ms=4,
                                lw=1.0 if style == "-" else 0.7)
        rows0 = (studies[0].ref_rows or studies[0].rows) if studies else []
        if rows0:
            # every member compared (the reference of a series in cfl is its last member)
            h = np.array(sorted({float(r.coarse) for r in rows0},
                                reverse=parameter != "n"), dtype=float)
            scale = max((r.sup_u if layer == "u" else r.sup_v) for r in rows0) or 1.0
            guide = h[0] / h if parameter == "n" else h / h[0]
            ax.plot(h, scale * guide, ":", color="0.5")
            ax.set_xscale("log", base=2)
            ax.set_xticks(h, [f"{k:g}" for k in h])
            ax.minorticks_off()
            if parameter == "cfl":
                ax.invert_xaxis()
        ax.set_yscale("log")
        ax.set_xlabel("$n$ (cells)" if parameter == "n" else "cfl (the step, as a fraction "
                      "of the stable one)")
        ax.set_ylabel(typeset(f"error of {layer} at t = T"))
        ax.set_title(typeset("standing layer u" if layer == "u" else "rolling layer v"))
        ax.grid(True, which="major", lw=0.3)
    fig.legend(handles=_convergence_legend(studies), loc="outside lower center", ncol=4,
               frameon=False)
    if studies:
        st = studies[0]
        ref = f"{int(st.reference)}" if parameter == "n" else f"{st.reference:g}"
        fig.suptitle(typeset(f"{st.scenario}: errors at T = {st.time:g} against {parameter} = "
                             f"{ref}" + (f" (n = {st.mesh})" if parameter == "cfl" else "")))
    return save_figure(fig, path)


def _convergence_legend(studies: Sequence[Any]) -> list[Any]:
    """The legend of :func:`plot_convergence`: a colour per model, a marker per norm, a line
    style per comparison."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f"C{c}", lw=2.0, label=st.model)
               for c, st in enumerate(studies)]
    handles += [
        Line2D([], [], color="0.3", ls="", marker="o", ms=4, label="sup norm"),
        Line2D([], [], color="0.3", ls="", marker="s", ms=4, label="L1 norm"),
        Line2D([], [], color="0.3", ls="-", lw=1.0, label="against the reference"),
        Line2D([], [], color="0.3", ls="--", lw=0.7, label="against the next member"),
        Line2D([], [], color="0.5", ls=":", label="first order"),
    ]
    return handles


# --- mass versus beta (closing remark of Section 7) ---------------------------------------------


@styled
def plot_mass_vs_beta(study: Any, path: str | Path) -> Path:
    """The relative corrected mass change against beta, one colour per model, one line per
    mesh (darker: finer)."""
    plt = agg()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10.6, 3.8), layout="constrained")
    b = np.asarray(study.betas)
    shades = np.linspace(0.35, 1.0, len(study.ns))
    for c, m in enumerate(study.models):
        for j, n in enumerate(study.ns):
            rel = np.asarray(study.relative[m][j], dtype=float)
            size = np.maximum(np.abs(rel), 1e-17)  # exact zeros drawn at the round-off floor
            label = m if len(study.ns) == 1 else f"{m}, $n$ = {n}"
            style = dict(color=f"C{c}", alpha=shades[j])
            ax.semilogy(b, size, "-", lw=1.0, label=label, **style)
            gain = rel > 0
            ax.semilogy(b[gain], size[gain], "o", ms=5, **style)
            ax.semilogy(b[~gain], size[~gain], "o", mfc="white", ms=5, **style)
            ax2.plot(b, np.asarray(study.of_rolling[m][j]) * 100, "-o", ms=4, label=label,
                     **style)
    ax.set_ylabel("|mass change - inflow + outflow| / (initial mass + inflow)\n"
                  "(filled: gained, open: lost)", fontsize=8)
    ax2.set_ylabel("the same, signed, in % of initial rolling mass + inflow", fontsize=8)
    ax2.set_yscale("symlog", linthresh=1.0)  # linear within +-1 %, logarithmic beyond
    ax2.axhline(0.0, color="0.5", lw=0.6)
    for a in (ax, ax2):
        if (b > 0).all() and b.size > 1:
            a.set_xscale("log", base=2)
            a.set_xticks(b, [f"{x:g}" for x in b])
            a.minorticks_off()
        a.set_xlabel(typeset("beta"))
        a.grid(True, lw=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=6.5)
    meshes = ", ".join(str(n) for n in study.ns)
    fig.suptitle(f"{study.scenario}: mass gained (+) or lost (−) by the scheme at the end "
                 f"($n$ = {meshes})")
    return save_figure(fig, path)
