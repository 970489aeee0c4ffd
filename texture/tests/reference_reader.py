"""Reads a spectral EXR written by `uplift texture` with colour-science's reader of the layout
(`colour.io.read_spectral_image_Fichet2021`, with OpenImageIO) and compares every band of every
texel with `uplift query` on the same model and texel: a reflectance texture (`T` bands), and
an HDR environment map through an emission model (`S0` bands).

Run by .ci/run in a fresh venv: python texture/tests/reference_reader.py target/release/uplift
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import colour


def main(uplift: str) -> None:
    work = Path(tempfile.mkdtemp(prefix="uplift-fichet-"))
    model = work / "m.uplift"
    subprocess.run(
        [uplift, "fit", "--atlas", "tcs", "--depth", "3", "--out", str(model), "--quiet"],
        check=True,
        capture_output=True,
    )
    h, w = 5, 7
    img = np.zeros((h, w, 3), np.uint8)
    for y in range(h):
        for x in range(w):
            img[y, x] = (36 * x + 10, 50 * y + 5, 220 - 30 * x)
    png = work / "chart.png"
    out = oiio.ImageOutput.create(str(png))
    out.open(str(png), oiio.ImageSpec(w, h, 3, "uint8"))
    out.write_image(img)
    out.close()
    subprocess.run(
        [uplift, "texture", str(png), "--model", str(model), "--out", str(work / "out")],
        check=True,
        capture_output=True,
    )
    components = colour.io.read_spectral_image_Fichet2021(str(work / "out" / "chart.spectral.exr"))
    assert "T" in components, f"no reflective bands read: {sorted(components)}"
    wavelengths, values = components["T"]
    assert len(wavelengths) == 81 and wavelengths[0] == 380 and wavelengths[-1] == 780, wavelengths
    assert values.shape == (h, w, 81), values.shape

    lines = "".join(f"{r} {g} {b}\n" for r, g, b in img.reshape(-1, 3))
    answer = subprocess.run(
        [uplift, "query", "--model", str(model), "--encoding", "srgb8"],
        input=lines,
        check=True,
        capture_output=True,
        text=True,
    )
    expected = np.array(
        [[float(v) for v in line.split(",")] for line in answer.stdout.splitlines()]
    ).reshape(h, w, 81)
    # The EXR holds half floats: 11 significant bits.
    worst = float(np.max(np.abs(values - expected)))
    assert worst <= 1e-3, f"largest band difference {worst}"
    print(f"colour-science read {h}x{w} texels x 81 bands; largest difference from uplift query {worst:.2e}")
    emissive(uplift, work)


def emissive(uplift: str, work: Path) -> None:
    """An HDR map (linear RGB radiance up to 1e5) through an emission model: emissive bands."""
    model = work / "lights.uplift"
    subprocess.run(
        [uplift, "fit", "--emission", "--out", str(model), "--quiet"],
        check=True,
        capture_output=True,
    )
    h, w = 3, 4
    rgb = np.zeros((h, w, 3), np.float32)
    for y in range(h):
        for x in range(w):
            rgb[y, x] = np.array((0.5 + x, 0.3 + 2 * y, 0.2 + x * y)) * 10.0 ** (x + y - 1)
    sky = work / "sky.exr"
    out = oiio.ImageOutput.create(str(sky))
    out.open(str(sky), oiio.ImageSpec(w, h, 3, "float"))
    out.write_image(rgb)
    out.close()
    subprocess.run(
        [uplift, "texture", str(sky), "--model", str(model), "--out", str(work / "sky")],
        check=True,
        capture_output=True,
    )
    components = colour.io.read_spectral_image_Fichet2021(str(work / "sky" / "sky.spectral.exr"))
    assert "S0" in components, f"no emissive bands read: {sorted(components)}"
    wavelengths, values = components["S0"]
    assert len(wavelengths) == 81 and wavelengths[0] == 380 and wavelengths[-1] == 780, wavelengths
    assert values.shape == (h, w, 81), values.shape
    lines = "".join(f"{r!r} {g!r} {b!r}\n" for r, g, b in rgb.reshape(-1, 3).astype(float))
    answer = subprocess.run(
        [uplift, "query", "--model", str(model)],
        input=lines,
        check=True,
        capture_output=True,
        text=True,
    )
    expected = np.array(
        [[float(v) for v in line.split(",")] for line in answer.stdout.splitlines()]
    ).reshape(h, w, 81)
    # Float bands: relative to each texel's peak.
    worst = float(np.max(np.abs(values - expected) / np.max(expected, axis=2, keepdims=True)))
    assert worst <= 1e-6, f"largest emissive band difference {worst} of the peak"
    print(f"colour-science read {h}x{w} emissive texels x 81 bands; largest difference {worst:.1e} of the peak")


if __name__ == "__main__":
    main(sys.argv[1])
