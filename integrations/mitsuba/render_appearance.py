#!/usr/bin/env python3
"""The ColorChecker as 24 appearance constraints, rendered in Mitsuba 3 under D65 and F11.

Each patch of the ColorChecker Classic (data/colorchecker24.csv: measured reflectances) becomes
an appearance constraint: its RGB is the patch's 8-bit sRGB texel (the colour of the measured
spectrum under D65, as the texture stores it), its F11 target the measured patch's own CIELAB
under F11 (relative to F11's white). The measured spectrum is one of the texel colour's metamers,
so the target lies inside the colour's F11 mismatch region by construction, and a model fitted
with these constraints renders "the real chart under F11" from nothing but an sRGB texture.

    python render_appearance.py --write-csv     # data/colorchecker-fl11.csv from the spectra
    python render_appearance.py                 # fit, render, compare, write the figure
    python render_appearance.py --width 96 --spp 64 --variant scalar_spectral
    python render_appearance.py --write-csv --toward-centre 0.25 --csv art.csv  # art-directed
    python render_appearance.py --csv art.csv   # docs/mitsuba-appearance-art.png

Fits the model with the CLI (`uplift fit --appearance data/colorchecker-fl11.csv --atlas munsell
--report …`; the binary is $UPLIFT_CLI, or `--cli`, or built by cargo), renders the chart with
Mitsuba's `bitmap` (the sigmoid table), `uplift_bitmap` (the model) and the measured spectra
(the frame check) under each light, and prints per light and material the CIEDE2000 of each
patch against its target: under F11 the CSV's targets, under D65 the measured chart's own
colours. Colours are taken relative to each render's white strip, that is to the light's own
white, as the targets are. The scene has no floor: every point of the chart sees the same
uniform sky, so the white strip's light is the patches' light. Writes
`<docs>/mitsuba-appearance.png` (rows D65, F11; columns bitmap, uplift_bitmap, the targets as
flat swatches) and `<out>/appearance-results.json`.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time

import numpy as np

import uplift

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import chart_scene  # noqa: E402

SPECTRA_CSV = os.path.join(HERE, "data", "colorchecker24.csv")
APPEARANCE_CSV = os.path.join(HERE, "data", "colorchecker-fl11.csv")
# The light the targets are for (the package's canonical name of CIE FL11) and the lights drawn.
TARGET_LIGHT = "F11"
LIGHTS = ("D65", "F11")
# Materials rendered: Mitsuba's bitmap, uplift_bitmap, the measured spectra (the frame check).
MATERIALS = ("bitmap", "uplift", "measured")
COLUMNS = ("bitmap", "uplift", "targets")
# Light from the sky straight off the chart: BSDF sampling of a diffuse surface under a constant
# sky has no variance but the wavelengths', which a stratified sampler spreads evenly.
INTEGRATOR = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
SAMPLER = "stratified"


def colorchecker_chart() -> chart_scene.Chart:
    """The 24 patches in chart order (4 rows of 6), their texels the 8-bit sRGB of the measured
    spectra under D65, clipped to the gamut and kept off its faces: the cyan patch lies just
    outside sRGB (linear R -0.033), and a constraint with a channel exactly 0 is rejected by the
    fit as outside the gamut (its spectrum's RGB comes back a rounding error below 0), so a 0
    becomes 1 (linear 0.0003)."""
    with open(SPECTRA_CSV, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    if [float(w) for w in header[1:]] != list(np.arange(380.0, 781.0, 5.0)):
        raise ValueError(f"{SPECTRA_CSV}: columns are not 380-780 nm at 5 nm")
    names = [r[0] for r in body]
    spectra = np.array([[float(v) for v in r[1:]] for r in body])
    rgb = uplift.reflectance_rgb(spectra)
    return chart_scene.Chart(
        names=names,
        spectra=spectra,
        texels=np.maximum(uplift.to_srgb8(np.clip(rgb, 0.0, 1.0)), 1),
        cols=6,
        rows=4,
    )


def appearance_rows(chart: chart_scene.Chart) -> list[list[str]]:
    """The appearance CSV: one F11 target per patch, the measured patch's CIELAB under F11."""
    lab = uplift.reflectance_lab(chart.spectra, TARGET_LIGHT)
    rows = [["name", "r", "g", "b", "encoding", "illuminant", "L", "a", "b"]]
    for name, texel, (L, a, b) in zip(chart.names, chart.texels, lab):
        rows.append(
            [name, *[str(int(v)) for v in texel], "srgb8", TARGET_LIGHT]
            + [f"{L:.4f}", f"{a:.4f}", f"{b:.4f}"]
        )
    return rows


def write_csv(path: str = APPEARANCE_CSV, rows: list[list[str]] | None = None) -> str:
    if rows is None:
        rows = appearance_rows(colorchecker_chart())
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    return path


def art_directed_rows(chart: chart_scene.Chart, cli: str, toward: float) -> list[list[str]]:
    """The appearance CSV with each F11 target moved `toward` (0 to 1) of the way from the
    measured patch's colour to the centre of its texel's F11 mismatch region (the mean XYZ of
    the boundary points `uplift mismatch --json` samples). The region is convex in XYZ and holds
    both ends, so the moved target lies inside it; the fit checks it again."""
    rows = appearance_rows(chart)
    for row, texel in zip(rows[1:], chart.texels):
        cmd = [cli, "mismatch", "--rgb", *[str(int(v)) for v in texel], "--encoding", "srgb8"]
        cmd += ["--under", TARGET_LIGHT, "--json"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")
        region = json.loads(r.stdout)
        # The light's white (Y = 1), from a point given both as XYZ and as CIELAB.
        answer = region["answer"]
        lab = np.array([answer["lab"][k] for k in "lab"])
        white = np.asarray(answer["xyz"]) / lab_to_xyz(lab, np.ones(3))
        centre = np.mean([p["xyz"] for p in region["boundary"]], axis=0)
        measured = lab_to_xyz(np.array([float(v) for v in row[6:9]]), white)
        moved = uplift.xyz_to_lab(measured + toward * (centre - measured), white)
        row[6:9] = [f"{v:.4f}" for v in moved]
    return rows


def read_targets(path: str = APPEARANCE_CSV) -> tuple[list[str], np.ndarray]:
    """(names, (n, 3) CIELAB) of the F11 targets in the appearance CSV, in file order."""
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["illuminant"] == TARGET_LIGHT]
    return [r["name"] for r in rows], np.array([[float(r[k]) for k in "Lab"] for r in rows])


def find_cli() -> str:
    """The `uplift` binary: $UPLIFT_CLI, else this repository's debug build, brought up to date
    by cargo."""
    exe = os.environ.get("UPLIFT_CLI")
    if exe:
        return exe
    subprocess.run(["cargo", "build", "-q", "-p", "uplift-cli"], cwd=ROOT, check=True)
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    return os.path.join(target, "debug", "uplift")


def fit_model(cli: str, out_dir: str, csv_path: str = APPEARANCE_CSV, atlas: bool = True):
    """Fits the model of the appearance constraints (and the Munsell atlas) with the CLI →
    (model path, fit report dict, seconds)."""
    stem = os.path.splitext(os.path.basename(csv_path))[0]
    model = os.path.join(out_dir, f"{stem}.uplift")
    report = os.path.join(out_dir, f"{stem}.report.json")
    cmd = [cli, "fit", "--appearance", csv_path, "--out", model, "--report", report, "--quiet"]
    if atlas:
        cmd += ["--atlas", "munsell"]
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    with open(report) as f:
        return model, json.load(f), seconds


def lab_to_xyz(lab: np.ndarray, white: np.ndarray) -> np.ndarray:
    """CIELAB relative to `white` → XYZ (the inverse of uplift.xyz_to_lab)."""
    lab = np.asarray(lab, dtype=np.float64)
    fy = (lab[..., 0] + 16.0) / 116.0
    f = np.stack([fy + lab[..., 1] / 500.0, fy, fy - lab[..., 2] / 200.0], axis=-1)
    d = 6.0 / 29.0
    t = np.where(f > d, f**3, 3 * d * d * (f - 4.0 / 29.0))
    return t * np.asarray(white, dtype=np.float64)


def references(chart: chart_scene.Chart, targets: np.ndarray) -> dict:
    """What each light's renders are compared with: under F11 the targets, under D65 the measured
    chart's colours (the texels were made from them)."""
    return {TARGET_LIGHT: targets, "D65": np.asarray(uplift.reflectance_lab(chart.spectra, "D65"))}


def compare(chart, images: dict, refs: dict) -> dict:
    """Per light and material: CIEDE2000 of each patch interior against the light's reference."""
    table = {}
    for light, ref in refs.items():
        table[light] = {}
        for material in MATERIALS:
            if (light, material) not in images:
                continue
            lab = chart_scene.patch_lab(chart, images[(light, material)])
            de = np.asarray(uplift.delta_e2000(lab, ref))
            worst = int(np.argmax(de))
            table[light][material] = {
                "avg": float(de.mean()),
                "max": float(de.max()),
                "worst": chart.names[worst],
                "per_patch": [float(x) for x in de],
            }
    return table


def swatches(chart, image: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """A copy of the render `image` with every patch (whole, no inset) painted flat in its
    reference colour, as XYZ relative to the render's white strip."""
    _, white = chart_scene.patch_xyz(chart, image)
    xyz = lab_to_xyz(ref, white)
    chart_rows, _, _ = chart_scene.chart_pixels(chart, image)
    out = image.copy()
    for k in range(len(chart.names)):
        rows, cols = chart.patch_box(k, image.shape[1], chart_rows, inset=0.0)
        out[rows, cols] = xyz[k]
    return out


def picture(chart, images: dict, refs: dict, lights, path: str, gap: int = 6) -> None:
    """Writes the lights × (bitmap, uplift_bitmap, targets) grid as one PNG."""
    import mitsuba as mi
    from render_chart import to_display

    tiles = []
    for light in lights:
        row = [images[(light, "bitmap")], images[(light, "uplift")]]
        row.append(swatches(chart, images[(light, "uplift")], refs[light]))
        tiles.append([to_display(t, chart) for t in row])
    h, w = tiles[0][0].shape[:2]
    shape = (len(lights) * (h + gap) - gap, len(COLUMNS) * (w + gap) - gap, 3)
    grid = np.full(shape, 255, np.uint8)
    for i, row in enumerate(tiles):
        for j, tile in enumerate(row):
            grid[i * (h + gap) : i * (h + gap) + h, j * (w + gap) : j * (w + gap) + w] = tile
    bmp = mi.Bitmap(grid, mi.Bitmap.PixelFormat.RGB)
    bmp.set_srgb_gamma(True)
    bmp.write(path)


def run(
    model_path: str,
    width: int,
    spp: int,
    lights=LIGHTS,
    texture_dir: str | None = None,
    materials=MATERIALS,
    csv_path: str = APPEARANCE_CSV,
) -> dict:
    """Renders every light × material of the ColorChecker and compares them with the targets."""
    from render_chart import render

    chart = colorchecker_chart()
    names, targets = read_targets(csv_path)
    if names != chart.names:
        raise ValueError(f"{csv_path} names its patches {names}, the chart {chart.names}")
    tdir = chart_scene.ensure_dir(texture_dir or HERE)
    texture = chart_scene.write_texture(chart, os.path.join(tdir, "colorchecker.png"))
    images, seconds = {}, {}
    for light in lights:
        for material in materials:
            d = chart_scene.scene(
                chart,
                light,
                material,
                texture,
                model_path,
                width,
                spp,
                floor=False,
                integrator=INTEGRATOR,
                sampler=SAMPLER,
            )
            images[(light, material)], seconds[(light, material)] = render(d)
    refs = {k: v for k, v in references(chart, targets).items() if k in lights}
    return {
        "chart": chart,
        "images": images,
        "seconds": seconds,
        "refs": refs,
        "table": compare(chart, images, refs),
    }


def print_table(table: dict, lights) -> None:
    print("| light | compared with | uplift_bitmap ΔE2000 avg / max | bitmap avg / max "
          "| measured spectra avg / max |")
    print("|---|---|---|---|---|")
    for light in lights:
        t = table[light]
        what = "the targets" if light == TARGET_LIGHT else "the measured chart"
        cells = [
            f"{t[m]['avg']:.3f} / {t[m]['max']:.3f} ({t[m]['worst']})" if m in t else "–"
            for m in ("uplift", "bitmap", "measured")
        ]
        print(f"| {light} | {what} | " + " | ".join(cells) + " |")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--write-csv", action="store_true", help="write --csv and stop")
    p.add_argument("--csv", default=APPEARANCE_CSV, help="the appearance CSV")
    p.add_argument(
        "--toward-centre",
        type=float,
        default=0.0,
        help="--write-csv: move each target this share of the way to its region's centre",
    )
    p.add_argument("--model", help="a model file (default: fit one with the CLI into --out)")
    p.add_argument("--cli", help="the uplift binary (default: $UPLIFT_CLI or the debug build)")
    p.add_argument("--no-atlas", action="store_true", help="fit the 24 constraints alone")
    p.add_argument("--width", type=int, default=384)
    p.add_argument("--spp", type=int, default=256)
    p.add_argument("--variant", default="llvm_ad_spectral")
    p.add_argument("--out", default=os.path.join("target", "mitsuba"))
    p.add_argument("--docs", default="docs", help="where the figure goes ('' for none)")
    a = p.parse_args()
    if a.write_csv:
        chart = colorchecker_chart()
        if a.toward_centre:
            rows = art_directed_rows(chart, a.cli or find_cli(), a.toward_centre)
        else:
            rows = appearance_rows(chart)
        print(f"wrote {write_csv(a.csv, rows)}")
        return 0

    from render_chart import set_variant

    try:
        set_variant(a.variant)
    except (ImportError, AttributeError, RuntimeError) as e:
        print(f"variant {a.variant} is not available here ({e}); try --variant scalar_spectral")
        return 2
    out = chart_scene.ensure_dir(a.out)
    model_path = a.model
    if model_path is None:
        model_path, report, secs = fit_model(
            a.cli or find_cli(), out, a.csv, atlas=not a.no_atlas
        )
        met = report["report"]["appearance"]
        worst = max(t["delta_e2000"] for c in met for t in c["targets"])
        print(
            f"fitted {model_path} in {secs:.1f} s: {report['constraints']} constraints kept, "
            f"{len(met)} appearance constraints, worst target ΔE2000 {worst:.2e}"
        )
    result = run(model_path, a.width, a.spp, LIGHTS, out, csv_path=a.csv)
    print(f"{a.variant}, {a.width} px wide, {a.spp} spp, 24 patches, model {model_path}")
    print_table(result["table"], LIGHTS)
    if a.docs:
        stem = os.path.splitext(os.path.basename(a.csv))[0]
        suffix = "" if os.path.abspath(a.csv) == APPEARANCE_CSV else f"-{stem}"
        path = os.path.join(chart_scene.ensure_dir(a.docs), f"mitsuba-appearance{suffix}.png")
        picture(result["chart"], result["images"], result["refs"], LIGHTS, path)
        print(f"\nfigure: {path} (rows {', '.join(LIGHTS)}; columns {', '.join(COLUMNS)})")
    with open(os.path.join(out, "appearance-results.json"), "w") as f:
        json.dump(
            {
                "variant": a.variant,
                "width": a.width,
                "spp": a.spp,
                "model": model_path,
                "table": result["table"],
                "seconds": {f"{l}-{m}": s for (l, m), s in result["seconds"].items()},
            },
            f,
            indent=2,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
