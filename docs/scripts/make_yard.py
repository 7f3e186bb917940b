"""Write the rasters of the ``stockpile`` example: a 40 m x 30 m yard and its push wall.

Run from the repository root (needs rasterio: ``pip install 'grainflow[geo]'``)::

    python docs/scripts/make_yard.py

``src/grainflow/examples/yard.tif``: a GeoTIFF (ETRS89 / UTM zone 32N, EPSG:25832) of 0.5 m
cells, one per node of an 80 x 60 grid (40 m x 30 m between the outer nodes), the ground's
height above the yard's datum: 0 on the concrete pad, nodata where the yard ends (the cells
beyond its north-east corner, cut off by the access road). ``yard-wall.asc``: an ESRI ASCII grid
of the same cells, 1 along the push wall on the west side, 0 elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[2] / "src" / "grainflow" / "examples"
X0, Y0 = 500_000.0, 5_700_000.0  # the centre of the lower-left cell, m (UTM 32N)
H = 0.5                          # cell size, m
NX, NY = 81, 61                  # cells (= nodes) along x and y
NODATA = -9999.0


def main() -> None:
    import rasterio
    from rasterio.crs import CRS
    from rasterio.transform import from_origin

    x = X0 + H * np.arange(NX)
    y = Y0 + H * np.arange(NY)
    xx, yy = np.meshgrid(x, y)
    ground = np.zeros((NY, NX))
    road = (xx - X0) + (yy - Y0) > 60.0  # the corner cut off by the access road
    ground[road] = NODATA
    west = X0 - H / 2  # the outer edge of the first column of cells
    north = Y0 + H * (NY - 1) + H / 2
    profile = {"driver": "GTiff", "width": NX, "height": NY, "count": 1, "dtype": "float32",
               "crs": CRS.from_epsg(25832), "transform": from_origin(west, north, H, H),
               "nodata": NODATA}
    with rasterio.open(HERE / "yard.tif", "w", **profile) as dst:
        dst.write(ground[::-1].astype(np.float32), 1)  # north up: the first row is the north
    wall = ((xx - X0) <= 1.0) & ~road
    header = (f"ncols {NX}\nnrows {NY}\nxllcenter {X0}\nyllcenter {Y0}\ncellsize {H}\n"
              f"nodata_value {NODATA:g}\n")
    rows = "\n".join(" ".join("1" if c else "0" for c in row) for row in wall[::-1])
    (HERE / "yard-wall.asc").write_text(header + rows + "\n")
    print(f"wrote {HERE / 'yard.tif'} and {HERE / 'yard-wall.asc'}")


if __name__ == "__main__":
    main()
