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
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), squeeze=False)
    parameter = studies[0].parameter if studies else "n"
    for j, layer in enumerate(("u", "v")):
        ax = axes[0, j]
        for c, st in enumerate(studies):
            for rows, style, what in ((st.ref_rows, "-", "vs reference"),
                                      (st.rows, "--", "vs next")):
                h = np.array([r.coarse for r in rows], dtype=float)
                for norm, marker in (("sup", "o"), ("l1", "s")):
                    e = np.array([getattr(r, f"{norm}_{layer}") for r in rows])
                    ok = e > 0
                    if ok.any():
                        ax.plot(h[ok], e[ok], style + marker, color=f"C{c}", ms=4,
                                lw=1.0 if style == "-" else 0.7,
                                label=f"{st.model}, {'sup' if norm == 'sup' else 'L1'} {what}")
        if studies and studies[0].values:
            h = np.array(studies[0].values[:-1] if studies[0].ref_rows else studies[0].values,
                         dtype=float)
            rows0 = studies[0].ref_rows or studies[0].rows
            scale = max((r.sup_u if layer == "u" else r.sup_v) for r in rows0) or 1.0
            guide = h[0] / h if parameter == "n" else h / h[0]
            ax.plot(h, scale * guide, ":", color="0.5", label="first order")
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
        ax.legend(fontsize=5.5)
    if studies:
        st = studies[0]
        ref = f"{int(st.reference)}" if parameter == "n" else f"{st.reference:g}"
        fig.suptitle(typeset(f"{st.scenario}: errors at T = {st.time:g} against {parameter} = "
                             f"{ref}" + (f" (n = {st.mesh})" if parameter == "cfl" else "")))
    fig.tight_layout()
    return save_figure(fig, path)


# --- mass versus beta (closing remark of Section 7) ---------------------------------------------


@styled
def plot_mass_vs_beta(study: Any, path: str | Path) -> Path:
    """The relative corrected mass change against beta, one colour per model, one line per
    mesh (darker: finer)."""
    plt = agg()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9.6, 3.8))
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
    ax.legend(fontsize=6, loc="best")
    meshes = ", ".join(str(n) for n in study.ns)
    fig.suptitle(f"{study.scenario}: mass gained (+) or lost (−) by the scheme at the end "
                 f"($n$ = {meshes})")
    fig.tight_layout()
    return save_figure(fig, path)
