"""What the GIF palette of a 2-D animation keeps: the colour bars' levels and the colour error
of every frame against the frame as drawn, for the shipped `cone` example; the length, size and
rate chosen; the size of the report page of the run.

    python docs/scripts/animation_palette.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image

from grainflow.examples import example_path
from grainflow.playback import Playback
from grainflow.report import write_report
from grainflow.run.simulation import simulate
from grainflow.viz.animation import DEFAULT_SIZE_2D, animate, map_scene, palette, render_frames


def main() -> None:
    ds = simulate(str(example_path("cone")))
    scene = map_scene(ds, "cone", DEFAULT_SIZE_2D)
    frames = list(render_frames(scene))
    height = frames[0].shape[0]
    bars = [ax.get_window_extent() for ax in scene.fig.axes if ax.get_label() == "<colorbar>"]
    shared = palette(frames, scene.cmaps)
    gif = [np.asarray(Image.fromarray(f).quantize(palette=shared, dither=Image.Dither.NONE)
                      .convert("RGB")).astype(int) for f in frames]
    error = [np.abs(g - f.astype(int)) for g, f in zip(gif, frames, strict=True)]
    print(f"{len(frames)} frames of {frames[0].shape[1]}x{height} px")
    print(f"colour error over all frames: mean {np.mean([e.mean() for e in error]):.2f}, "
          f"99.9th percentile {np.percentile(np.concatenate([e.ravel() for e in error]), 99.9):.0f}"
          f" of 255 per channel")
    for name, cmap, box in zip(("u", "v"), scene.cmaps, bars, strict=True):
        ramp = np.round(255 * matplotlib.colormaps[cmap](np.linspace(0, 1, 256))[:, :3])
        col = round((box.x0 + box.x1) / 2)
        rows = slice(round(height - box.y1) + 2, round(height - box.y0) - 2)
        drawn, kept = frames[-1][rows, col].astype(int), gif[-1][rows, col]
        on_ramp = np.abs(drawn[:, None, :] - ramp[None]).max(axis=2).min(axis=1) <= 1
        level = np.abs(kept[on_ramp][:, None, :] - ramp[None]).max(axis=2).argmin(axis=1)
        print(f"colour bar of {name}: {len({tuple(c) for c in drawn})} colours drawn, "
              f"{len(set(level.tolist()))} of the 256 levels kept; largest jump between "
              f"rows {np.abs(np.diff(level)).max()} levels; largest error "
              f"{np.abs(kept[on_ramp] - drawn[on_ramp]).max()} of 255 per channel")
    playback = Playback()
    print(f"default rate {playback.rate(len(frames)):.3g} frames/s, "
          f"{playback.frame_ms(len(frames))} ms a frame, "
          f"{len(frames) * playback.frame_ms(len(frames)) / 1000:.2f} s")
    with tempfile.TemporaryDirectory() as folder:
        path = animate(ds, Path(folder) / "cone.gif")
        page = write_report([ds], Path(folder) / "cone.html")
        print(f"GIF {path.stat().st_size / 1e6:.2f} MB; report page "
              f"{page.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
