#!/usr/bin/env python3
"""Writes colorchecker24.csv beside this file from the colour-science package (dev-time only:
`pip install colour-science` in a scratch environment; nothing in the repository imports it).

    python integrations/mitsuba/data/extract_colorchecker.py

The data set is `colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]`: the 24 patches of the
ColorChecker Classic, 380-780 nm at 5 nm (the package's grid, so no resampling), the same values
as ISO 17321-1 according to colour-science. One row per patch, in chart order (row-major from dark
skin to black), columns `name,380,385,…,780`.
"""

import csv
import os

import colour
import numpy as np

DATASET = "ColorChecker N Ohta"


def main() -> None:
    sds = colour.SDS_COLOURCHECKERS[DATASET]
    wl = np.arange(380, 781, 5)
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "colorchecker24.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["name", *[str(x) for x in wl]])
        for name, sd in sds.items():
            if not np.array_equal(sd.wavelengths, wl):
                raise SystemExit(f"{name}: wavelengths {sd.wavelengths} are not 380-780 nm at 5 nm")
            w.writerow([name, *[f"{v:g}" for v in sd.values]])
    print(f"{path}: {len(sds)} patches from colour-science {colour.__version__}, {DATASET!r}")


if __name__ == "__main__":
    main()
