"""Animations of results: every saved frame, as a GIF (Pillow) or an MP4 (ffmpeg).

* :func:`animate` -- the animation of a result, 1-D or 2-D by its dimensions;
* :func:`animate_profiles` -- 1-D: the standing layer filled, the rolling layer on top of it;
* :func:`animate_maps` -- 2-D: maps of ``u`` and ``v``, each with a colour bar fixed over the
  whole run (the colours of one height never change from frame to frame), contour lines of
  ``u`` at fixed heights.

Each frame carries its time and the running mass (a strip of ``mass(t)`` under the layers,
with the frame's time marked); legends sit outside the panels, never on the pile. The rate and
size follow :class:`grainflow.playback.Playback`: by default every animation lasts at least
3 s. A GIF's colours are one adaptive palette of 255 colours built from frames spread over the
run (the colour bars, drawn in every frame, hold every colour of the colour maps), so smooth
colour ramps do not band. Written atomically: a half-written animation is never left behind.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.fields import label
from grainflow.io import atomic_file
from grainflow.playback import Playback
from grainflow.viz.common import agg, animation_suffix, heading, pick_frames

__all__ = [
    "DEFAULT_SIZE_1D", "DEFAULT_SIZE_2D", "RAMP_COLOURS", "U_CMAP", "V_CMAP", "V_DECADES",
    "Scene", "animate", "animate_maps", "animate_profiles", "ffmpeg", "map_scene", "palette",
    "profile_scene", "render_frames", "time_labels", "write_gif", "write_mp4",
]

#: The default sizes of an animation [pixels].
DEFAULT_SIZE_1D = (800, 600)
DEFAULT_SIZE_2D = (1000, 640)
#: The colour maps of the standing and the rolling layer in 2-D (perceptually uniform).
U_CMAP, V_CMAP = "viridis", "magma_r"
#: The decades of ``v`` below its largest value that the map of ``v`` shows (its log scale).
V_DECADES = 3

_U_COLOR, _U_EDGE, _V_COLOR = "#c8a46e", "#7a5c2e", "#d62728"
_DPI = 100

#: ``update(i)`` draws frame ``i`` and returns the artists it drew.
Update = Callable[[int], list[Any]]


@dataclass(frozen=True)
class Scene:
    """A figure whose static parts are drawn once and a function drawing frame ``i``'s moving
    parts (which are all ``animated``: blitted over the static background)."""

    fig: Any
    update: Update
    frames: int
    #: the colour maps drawn, whose ramps a GIF's palette must keep smooth
    cmaps: tuple[str, ...] = ()


def time_labels(times: np.ndarray) -> list[str]:
    """``t = ...`` for every saved time, with the fewest significant digits (at least 3) that
    tell consecutive times apart."""
    values = [float(t) for t in np.asarray(times, dtype=float)]
    for digits in range(3, 13):
        text = [f"t = {t:.{digits}g}" for t in values]
        if len(set(text)) == len(text):
            return text
    return [f"t = {t!r}" for t in values]


def _figure(size: tuple[int, int], **kwargs: Any) -> Any:
    """A constrained-layout figure of exactly ``size`` pixels (Agg truncates: half a pixel
    more)."""
    plt = agg()
    w, h = size
    return plt.figure(figsize=((w + 0.5) / _DPI, (h + 0.5) / _DPI), dpi=_DPI,
                      layout="constrained", **kwargs)


def _clock(ax: Any, ds: Any) -> Update:
    """The strip of ``mass(t)`` under the layers; returns ``update(i)`` drawing frame ``i``'s
    time and mass (the strip's title) and a marker at its time."""
    times, mass = ds["time"].values, ds["mass"].values
    ax.plot(times, mass, color="0.35", lw=1.0)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set_xlabel(label("time"))
    ax.set_ylabel("mass", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_xlim(float(times[0]), float(times[-1]) if times[-1] > times[0] else 1.0)
    stamps = time_labels(times)
    left = ax.set_title(stamps[0], loc="left", fontsize=10, fontweight="bold")
    right = ax.set_title(f"mass = {float(mass[0]):.6g}", loc="right", fontsize=9)
    marker = ax.axvline(float(times[0]), color=_V_COLOR, lw=1.0)
    (dot,) = ax.plot([float(times[0])], [float(mass[0])], "o", color=_V_COLOR, ms=4)
    for artist in (left, right, marker, dot):
        artist.set_animated(True)

    def update(i: int) -> list[Any]:
        t, m = float(times[i]), float(mass[i])
        left.set_text(stamps[i])
        right.set_text(f"mass = {m:.6g}")
        marker.set_xdata([t, t])
        dot.set_data([t], [m])
        return [left, right, marker, dot]

    return update


def _surface(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u + v`` where the rolling layer lies and at the nodes next to it (NaN elsewhere: no
    line over bare ``u``)."""
    lying = v > 0
    lying[1:] |= v[:-1] > 0
    lying[:-1] |= v[1:] > 0
    return np.where(lying, u + v, np.nan)


def profile_scene(ds: Any, title: str = "", size: tuple[int, int] = DEFAULT_SIZE_1D) -> Scene:
    """The scene of :func:`animate_profiles`: the layers over the table, the mass strip below,
    the legend under the figure (outside the panels)."""
    from matplotlib.patches import Patch

    x = ds["x"].values
    us, vs = ds["u"].values, ds["v"].values
    fig = _figure(size)
    ax, strip = fig.subplots(2, 1, gridspec_kw={"height_ratios": [3, 1]})
    top = float(np.max(us + vs)) if us.size else 1.0
    ax.set_ylim(0.0, (top if top > 0 else 1.0) * 1.08)
    ax.set_xlim(float(x[0]), float(x[-1]))
    ax.set_xlabel(label("x"))
    ax.set_ylabel("height [L]")
    fig.suptitle(heading(ds, title, width=90), fontsize=10)
    fig.legend(handles=[Patch(color=_U_COLOR, label="standing layer u"),
                        Patch(color=_V_COLOR, label="rolling layer v (on top of u)")],
               loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    (u_line,) = ax.plot(x, us[0], color=_U_EDGE, lw=0.8, animated=True)
    (h_line,) = ax.plot(x, _surface(us[0], vs[0]), color=_V_COLOR, lw=0.9, animated=True)
    thin = ax.set_title(f"max v = {float(vs[0].max()):.3g}", loc="right", fontsize=8)
    thin.set_animated(True)
    clock = _clock(strip, ds)
    fills: list[Any] = []

    def update(i: int) -> list[Any]:
        u, v = us[i], vs[i]
        for artist in fills:
            artist.remove()
        fills[:] = [
            ax.fill_between(x, 0.0, u, color=_U_COLOR, lw=0, animated=True),
            ax.fill_between(x, u, u + v, where=v > 0, color=_V_COLOR, lw=0, interpolate=True,
                            animated=True),
        ]
        u_line.set_ydata(u)
        h_line.set_ydata(_surface(u, v))
        thin.set_text(f"max v = {float(v.max()):.3g}")
        return [*fills, u_line, h_line, thin, *clock(i)]

    return Scene(fig, update, int(ds.sizes["time"]))


def _extent(ds: Any) -> tuple[float, float, float, float]:
    x, y = ds["x"].values, ds["y"].values
    h = 0.5 * float(x[1] - x[0])
    return (float(x[0]) - h, float(x[-1]) + h, float(y[0]) - h, float(y[-1]) + h)


def _top(values: np.ndarray) -> float:
    top = float(np.max(values)) if values.size else 0.0
    return top if top > 0 else 1.0


def map_scene(ds: Any, title: str = "", size: tuple[int, int] = DEFAULT_SIZE_2D) -> Scene:
    """The scene of :func:`animate_maps`: ``u`` and ``v`` side by side, each with a colour bar
    fixed over the run, contour lines of ``u`` every fixed height step, the mass strip below."""
    import matplotlib
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import MaxNLocator

    us, vs = ds["u"].values, ds["v"].values
    x, y = ds["x"].values, ds["y"].values
    fig = _figure(size)
    grid = fig.add_gridspec(2, 2, height_ratios=[4, 1])
    ax_u, ax_v = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    strip = fig.add_subplot(grid[1, :])
    umax, vmax = _top(us), _top(vs)
    extent = _extent(ds)
    img_u = ax_u.imshow(us[0], origin="lower", extent=extent, cmap=U_CMAP, vmin=0.0, vmax=umax,
                        interpolation="nearest", animated=True)
    img_v = ax_v.imshow(vs[0], origin="lower", extent=extent, interpolation="nearest",
                        cmap=matplotlib.colormaps[V_CMAP].with_extremes(bad="white"),
                        norm=LogNorm(vmax * 10.0**-V_DECADES, vmax), animated=True)
    levels = [h for h in MaxNLocator(8).tick_values(0.0, umax) if 0.0 < h < umax]
    bar_u = fig.colorbar(img_u, ax=ax_u, label=label("u"), shrink=0.95)
    if levels:
        bar_u.ax.hlines(levels, 0, 1, colors="white", lw=0.6)
    fig.colorbar(img_v, ax=ax_v, label=f"{label('v')}, log scale", shrink=0.95, extend="min")
    for ax in (ax_u, ax_v):
        ax.set_xlabel(label("x"))
        ax.set_ylabel(label("y"))
    titles = [ax_u.set_title("", fontsize=9), ax_v.set_title("", fontsize=9)]
    for text in titles:
        text.set_animated(True)
    fig.suptitle(heading(ds, title, width=None), fontsize=10)
    clock = _clock(strip, ds)
    contours: list[Any] = []
    step = f"contours every {levels[0]:.3g}" if levels else "no contours"

    def update(i: int) -> list[Any]:
        u, v = us[i], vs[i]
        img_u.set_data(u)
        img_v.set_data(v)
        for artist in contours:
            artist.remove()
        contours[:] = []
        if levels and float(u.max()) > levels[0]:
            contours.append(ax_u.contour(x, y, u, levels=levels, colors="white",
                                         linewidths=0.5, alpha=0.8))
            contours[-1].set_animated(True)
        titles[0].set_text(f"standing layer u: max {float(u.max()):.3g} ({step})")
        titles[1].set_text(f"rolling layer v: max {float(v.max()):.3g} (white: v = 0)")
        return [img_u, img_v, *contours, *titles, *clock(i)]

    update(0)
    return Scene(fig, update, int(ds.sizes["time"]), (U_CMAP, V_CMAP))


def render_frames(scene: Scene) -> Iterator[np.ndarray]:
    """Every frame of ``scene`` as an ``(height, width, 3)`` array of bytes: the static parts
    drawn once (the layout then frozen), the moving parts blitted over them."""
    fig = scene.fig
    canvas = fig.canvas
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    for i in range(scene.frames):
        canvas.restore_region(background)
        for artist in scene.update(i):
            (artist.axes or fig).draw_artist(artist)
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


#: Palette entries given to each colour map's ramp (the rest go to the other colours drawn).
RAMP_COLOURS = 96


def _packed(rgb: np.ndarray) -> np.ndarray:
    return (rgb[..., 0].astype(np.uint32) << 16) | (rgb[..., 1].astype(np.uint32) << 8) \
        | rgb[..., 2].astype(np.uint32)


def palette(frames: list[np.ndarray], cmaps: tuple[str, ...] = ()) -> Any:
    """One adaptive palette of 255 colours for every frame of a GIF.

    Each colour map in ``cmaps`` gets :data:`RAMP_COLOURS` colours evenly spaced along its
    ramp (a step of about 1/96 of the ramp, below what the eye tells apart); the others are
    Pillow's octree quantization of the colours, drawn in up to 12 frames spread over the run,
    that those ramps do not already hold (within 6 of 255 per channel), each weighted by the
    square root of its pixel count.
    """
    import matplotlib
    from PIL import Image

    ramps = [np.round(255 * np.asarray(matplotlib.colormaps[c](
        np.linspace(0.0, 1.0, RAMP_COLOURS)))[:, :3]).astype(np.uint8) for c in cmaps]
    fixed = np.concatenate(ramps) if ramps else np.zeros((0, 3), np.uint8)
    sample = np.concatenate([frames[i][::2, ::2] for i in
                             pick_frames(np.arange(len(frames)), 12)]).reshape(-1, 3)
    values, counts = np.unique(_packed(sample), return_counts=True)
    colours = np.stack([(values >> 16) & 255, (values >> 8) & 255, values & 255], 1)
    if fixed.size:
        near = np.abs(colours[:, None, :].astype(int) - fixed[None].astype(int)).max(2)
        keep = near.min(1) > 6
        colours, counts = colours[keep], counts[keep]
    free = 255 - len(fixed)
    extra = np.zeros((0, 3), np.uint8)
    if len(colours):
        weighted = np.repeat(colours, np.ceil(np.sqrt(counts)).astype(int), axis=0)
        image = Image.fromarray(weighted.astype(np.uint8)[None])
        n = min(free, len(colours))
        quantized = image.quantize(colors=n, method=Image.Quantize.FASTOCTREE)
        extra = np.asarray((quantized.getpalette() or [])[: 3 * n], np.uint8).reshape(-1, 3)
    out = Image.new("P", (1, 1))
    out.putpalette(np.concatenate([fixed, extra]).ravel().tolist())
    return out


def write_gif(frames: Iterator[np.ndarray], path: Path, frame_ms: int,
              cmaps: tuple[str, ...] = ()) -> None:
    """The frames as a looping GIF with one adaptive palette (:func:`palette`), each shown
    ``frame_ms`` ms."""
    from PIL import Image

    rgb = list(frames)
    shared = palette(rgb, cmaps)
    images = [Image.fromarray(f).quantize(palette=shared, dither=Image.Dither.NONE)
              for f in rgb]
    del rgb
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=frame_ms, loop=0, optimize=False)


def ffmpeg() -> str | None:
    """The ffmpeg program matplotlib is set to use (``animation.ffmpeg_path``), if present."""
    import matplotlib

    return shutil.which(str(matplotlib.rcParams["animation.ffmpeg_path"]))


def write_mp4(frames: Iterator[np.ndarray], path: Path, fps: float) -> None:
    """The frames as an H.264 MP4 at ``fps`` frames a second, through ffmpeg's standard input.

    Raises
    ------
    ValueError
        Without ffmpeg, or when ffmpeg fails (its last line of error output).
    """
    program = ffmpeg()
    if program is None:
        raise ValueError(f"{path}: writing .mp4 needs ffmpeg, which is not installed")
    rate = Fraction(fps).limit_denominator(1000)
    process: Any = None
    try:
        for frame in frames:
            if process is None:
                h, w = frame.shape[:2]
                process = subprocess.Popen(
                    [program, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
                     "-s", f"{w}x{h}", "-framerate", f"{rate.numerator}/{rate.denominator}",
                     "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "18",
                     "-f", "mp4", str(path)],
                    stdin=subprocess.PIPE, stderr=subprocess.PIPE)
            try:
                process.stdin.write(frame.tobytes())
            except BrokenPipeError:  # ffmpeg stopped: its own message follows
                break
    finally:
        if process is not None:
            _, err = process.communicate()
            if process.returncode != 0:
                last = err.decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
                raise ValueError(f"{path}: ffmpeg failed ({last[0]})")


def animate(ds: Any, path: str | Path, title: str = "",
            playback: Playback | None = None) -> Path:
    """Animate every saved frame of a result: :func:`animate_maps` for a 2-D one, else
    :func:`animate_profiles`."""
    if tuple(ds["u"].dims) == ("time", "y", "x"):
        return animate_maps(ds, path, title, playback)
    return animate_profiles(ds, path, title, playback)


def animate_profiles(ds: Any, path: str | Path, title: str = "",
                     playback: Playback | None = None) -> Path:
    """Animate every saved frame of a 1-D run: the layers over the table, the mass below.

    Parameters
    ----------
    ds
        A 1-D result of :func:`grainflow.simulate`.
    path
        ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg).
    title
        Title above the animation; the model and its parameters are appended.
    playback
        Rate and size (:class:`~grainflow.playback.Playback`); default at least 3 s long,
        :data:`DEFAULT_SIZE_1D`.

    Raises
    ------
    ValueError
        For another suffix, or ``.mp4`` without ffmpeg.

    Notes
    -----
    The standing layer ``u`` is filled from the table up and the rolling layer drawn on top of
    it, from ``u`` to ``u + v``; the strip below is the mass ``∫(u + v) dx`` against time, the
    quantity of the ledger ``mass(t) - mass(0) = inflow(t) - outflow(t)``.
    """
    playback = (playback or Playback()).with_defaults(None, DEFAULT_SIZE_1D)
    return _write(lambda size: profile_scene(ds, title, size), Path(path), playback)


def animate_maps(ds: Any, path: str | Path, title: str = "",
                 playback: Playback | None = None) -> Path:
    """Animate every saved frame of a 2-D run: maps of ``u`` and ``v``, the mass below.

    Parameters
    ----------
    ds
        A 2-D result of :func:`grainflow.simulate`.
    path
        ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg).
    title
        Title above the animation; the model and its parameters are appended.
    playback
        Rate and size (:class:`~grainflow.playback.Playback`); default at least 3 s long,
        :data:`DEFAULT_SIZE_2D`.

    Raises
    ------
    ValueError
        For another suffix, or ``.mp4`` without ffmpeg.

    Notes
    -----
    Both colour bars span ``[0, max]`` of their layer over the whole run, so a colour means
    one height in every frame; the contour lines of ``u`` are at the same heights in every
    frame (marked on its colour bar). The strip below is the volume ``∬(u + v) dx dy`` against
    time, the quantity of the ledger (8.1)-(8.2) keep.
    """
    playback = (playback or Playback()).with_defaults(None, DEFAULT_SIZE_2D)
    return _write(lambda size: map_scene(ds, title, size), Path(path), playback)


def _write(make: Callable[[tuple[int, int]], Scene], path: Path, playback: Playback) -> Path:
    """Draw the scene ``make(size)`` and write its frames to ``path`` (atomically)."""
    suffix = animation_suffix(path)
    assert playback.size is not None
    w, h = playback.size
    size = (w - w % 2, h - h % 2) if suffix == ".mp4" else (w, h)  # H.264: even sides
    plt = agg()
    scene = make(size)
    try:
        with atomic_file(path, path.suffix) as tmp:
            if suffix == ".gif":
                write_gif(render_frames(scene), tmp, playback.frame_ms(scene.frames),
                          scene.cmaps)
            else:
                write_mp4(render_frames(scene), tmp, playback.rate(scene.frames))
    finally:
        plt.close(scene.fig)
    return path
