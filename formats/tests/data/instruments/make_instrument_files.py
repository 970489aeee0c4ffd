#!/usr/bin/env python3
"""Writes the instrument-shaped test files of this folder from the ColorChecker spectra in
integrations/mitsuba/data/colorchecker24.csv (N. Ohta's values, 380-780 nm at 5 nm; see that
folder's README). Hand-written in the shape of X-Rite i1Profiler's CGATS.17 export and of
ArgyllCMS's .ti3 and .sp files; no program of either vendor made them. Run from the repository
root: python3 formats/tests/data/instruments/make_instrument_files.py
"""
import csv
import os

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "..", "..", "..", "..", "integrations", "mitsuba", "data", "colorchecker24.csv")
CREATED = "December 24, 2026"


def chart():
    with open(SOURCE, newline="") as f:
        rows = list(csv.reader(f))
    grid = [float(x) for x in rows[0][1:]]
    return grid, [(r[0], [float(x) for x in r[1:]]) for r in rows[1:]]


def at(grid, values, lam):
    """Linear interpolation of the 5 nm data at lam (inside 380-780 nm)."""
    for j in range(len(grid) - 1):
        if grid[j] <= lam <= grid[j + 1]:
            t = (lam - grid[j]) / (grid[j + 1] - grid[j])
            return values[j] * (1 - t) + values[j + 1] * t
    raise ValueError(lam)


def ids(n):
    """Chart locations A1 … D6 (rows of six)."""
    return [f"{'ABCD'[k // 6]}{k % 6 + 1}" for k in range(n)]


def write(name, text):
    with open(os.path.join(HERE, name), "w", newline="\n") as f:
        f.write(text)


def i1profiler(grid, patches):
    """CGATS.17 as i1Profiler exports a ColorChecker measured with an i1Pro: 380-730 nm, 10 nm."""
    lams = list(range(380, 731, 10))
    fields = ["SAMPLE_ID", "SAMPLE_NAME"] + [f"SPECTRAL_NM{l}" for l in lams]
    lines = [
        "CGATS.17",
        'ORIGINATOR\t"i1Profiler"',
        f'CREATED\t"{CREATED}"',
        'INSTRUMENTATION\t"i1Pro 2"',
        'MEASUREMENT_CONDITION\t"M0"',
        'KEYWORD\t"SAMPLE_NAME"',
        f"NUMBER_OF_FIELDS\t{len(fields)}",
        "BEGIN_DATA_FORMAT",
        "\t".join(fields),
        "END_DATA_FORMAT",
        f"NUMBER_OF_SETS\t{len(patches)}",
        "BEGIN_DATA",
    ]
    for k, (name, v) in enumerate(patches):
        cells = [str(k + 1), f'"{name}"'] + [f"{at(grid, v, l):.5f}" for l in lams]
        lines.append("\t".join(cells))
    lines.append("END_DATA")
    write("colorchecker-i1profiler.txt", "\n".join(lines) + "\n")


def sphere_400_700(grid, patches):
    """CGATS.17 with `nm400` fields in percent, 400-700 nm at 10 nm (many sphere instruments)."""
    lams = list(range(400, 701, 10))
    fields = ["SAMPLE_ID", "SAMPLE_NAME"] + [f"nm{l}" for l in lams]
    lines = [
        "CGATS.17",
        'ORIGINATOR\t"hand-written test file"',
        f'CREATED\t"{CREATED}"',
        f"NUMBER_OF_FIELDS {len(fields)}",
        "BEGIN_DATA_FORMAT",
        " ".join(fields),
        "END_DATA_FORMAT",
        f"NUMBER_OF_SETS {len(patches)}",
        "BEGIN_DATA",
    ]
    for loc, (name, v) in zip(ids(len(patches)), patches):
        lines.append(" ".join([loc, f'"{name}"'] + [f"{100 * at(grid, v, l):.3f}" for l in lams]))
    lines.append("END_DATA")
    write("colorchecker-400-700.txt", "\n".join(lines) + "\n")


def argyll_ti3(grid, patches):
    """ArgyllCMS .ti3 as chartread writes a spectral reading: 380-730 nm, 36 bands, percent."""
    lams = list(range(380, 731, 10))
    fields = ["SAMPLE_ID", "SAMPLE_LOC"] + [f"SPEC_{l}" for l in lams]
    lines = [
        "CTI3   ",
        "",
        'DESCRIPTOR "Argyll Calibration Target chart information 3"',
        'ORIGINATOR "Argyll chartread"',
        f'CREATED "{CREATED}"',
        'KEYWORD "DEVICE_CLASS"',
        'DEVICE_CLASS "OUTPUT"',
        'KEYWORD "SPECTRAL_BANDS"',
        'SPECTRAL_BANDS "36"',
        'KEYWORD "SPECTRAL_START_NM"',
        'SPECTRAL_START_NM "380.000000"',
        'KEYWORD "SPECTRAL_END_NM"',
        'SPECTRAL_END_NM "730.000000"',
        'KEYWORD "SPECTRAL_NORM"',
        'SPECTRAL_NORM "100.000000"',
        'KEYWORD "SAMPLE_LOC"',
        "",
        f"NUMBER_OF_FIELDS {len(fields)}",
        "BEGIN_DATA_FORMAT",
        " ".join(fields),
        "END_DATA_FORMAT",
        "",
        f"NUMBER_OF_SETS {len(patches)}",
        "BEGIN_DATA",
    ]
    for k, (loc, (_, v)) in enumerate(zip(ids(len(patches)), patches)):
        lines.append(" ".join([str(k + 1), f'"{loc}"'] + [f"{100 * at(grid, v, l):.6f}" for l in lams]))
    lines.append("END_DATA")
    write("colorchecker-argyll.ti3", "\n".join(lines) + "\n")


def argyll_sp(grid, patches):
    """ArgyllCMS .sp spectrum, one set, at a spectrometer's irregular-looking 3.3 nm (122 bands)."""
    name, v = patches[13]  # green
    bands, start, end = 122, 380.0, 780.0
    step = (end - start) / (bands - 1)
    lams = [start + step * i for i in range(bands)]
    fields = [f"SPEC_{l:.0f}" for l in lams]
    lines = [
        "SPECT",
        "",
        f'DESCRIPTOR "{name} patch, hand-written test file"',
        'ORIGINATOR "Argyll spec2cie-shaped"',
        f'CREATED "{CREATED}"',
        'KEYWORD "SPECTRAL_BANDS"',
        f'SPECTRAL_BANDS "{bands}"',
        'KEYWORD "SPECTRAL_START_NM"',
        f'SPECTRAL_START_NM "{start:.6f}"',
        'KEYWORD "SPECTRAL_END_NM"',
        f'SPECTRAL_END_NM "{end:.6f}"',
        'KEYWORD "SPECTRAL_NORM"',
        'SPECTRAL_NORM "1.000000"',
        "",
        f"NUMBER_OF_FIELDS {bands}",
        "BEGIN_DATA_FORMAT",
        " ".join(fields),
        "END_DATA_FORMAT",
        "",
        "NUMBER_OF_SETS 1",
        "BEGIN_DATA",
        " ".join(f"{at(grid, v, l):.6f}" for l in lams),
        "END_DATA",
    ]
    write("green-3nm.sp", "\n".join(lines) + "\n")


if __name__ == "__main__":
    grid, patches = chart()
    i1profiler(grid, patches)
    sphere_400_700(grid, patches)
    argyll_ti3(grid, patches)
    argyll_sp(grid, patches)
