"""The command ``grainflow export``: a result out to GeoTIFF, ASCII grid, STL, VTK or CSV
(:mod:`grainflow.exporters`)."""

from __future__ import annotations

from pathlib import Path

import click

from grainflow.cli.common import check_folder, fail, one_line_os_errors, read_result

__all__ = ["export"]


@click.command()
@click.argument("result", type=click.Path(path_type=Path))
@click.option("--to", "to", type=click.Path(path_type=Path), required=True,
              help="The file to write: .tif, .asc, .stl, .vts, .vtk (one frame), .pvd (every "
                   "frame, for ParaView) or .csv (the diagnostics).")
@click.option("--time", "time", type=float,
              help="The saved frame nearest this time (default: the last).")
@click.option("--field", type=click.Choice(["u", "v", "surface"]), default="surface",
              show_default=True, help="What a .tif, .asc or .stl holds (surface: u + v).")
@click.option("--dtype", type=click.Choice(["float32", "float64"]), default="float32",
              show_default=True, help="The values of a .tif or .asc.")
@click.option("--profile", is_flag=True,
              help="With a .csv: the frame node by node (x, y, u, v, surface) instead of the "
                   "diagnostics.")
@one_line_os_errors
def export(result: Path, to: Path, time: float | None, field: str, dtype: str,
           profile: bool) -> None:
    """Export RESULT (a .nc or .zarr written by 'grainflow run') to the file --to names."""
    from grainflow.errors import ExportError
    from grainflow.exporters import EXPORT_SUFFIXES
    from grainflow.exporters import export as export_result

    if not result.exists():
        fail(f"{result}: no such file or folder")
    if to.suffix.lower() not in EXPORT_SUFFIXES:
        fail(f"--to {to}: exports are written as {', '.join(EXPORT_SUFFIXES)}")
    check_folder(to.parent, f"--to {to}")
    ds = read_result(result)
    try:
        done = export_result(ds, to, time=time, field=field, dtype=dtype, profile=profile)
    except ExportError as exc:
        fail(f"{result} --to {to}: {exc}")
    what = f": {done.frame.describe()}" if done.frame is not None else ""
    click.echo(f"wrote {', '.join(str(p) for p in done.paths)}{what}")
    for note in done.notes:
        click.echo(f"  {note}")
