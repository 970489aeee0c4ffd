#!/usr/bin/env python3
"""Renders the Munsell chart under three lights with three materials and compares each render
with the measured-spectra render, patch by patch, in CIEDE2000.

    python render_chart.py                       # 512 px wide, 64 spp, every in-gamut chip
    python render_chart.py --width 128 --spp 16 --patches 24 --variant scalar_spectral

Writes `<out>/<light>-<material>.exr` (CIE XYZ, linear), `<docs>/mitsuba-chart.png` (the 3 × 3
grid: lights down, materials across, each white-balanced to D65 by its white strip) and
`<out>/results.json`, and prints the table. Materials: `bitmap` (Mitsuba's built-in sigmoid
uplift of the texture), `uplift` (`uplift_bitmap` with an uplift model), `measured` (each chip's
measured spectrum, the ground truth).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time

import numpy as np
import mitsuba as mi
import drjit as dr

import uplift

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import chart_scene  # noqa: E402  (after the path and the variant)

MATERIALS = ("bitmap", "uplift", "measured")


def set_variant(name: str) -> str:
    """Selects a Mitsuba variant; vectorised variants get wavefront mode for the Python texture."""
    mi.set_variant(name)
    import uplift_mitsuba

    uplift_mitsuba.register()
    return name


def render(
    scene_dict: dict, python_texture: bool = False, pass_spp: int = 16, first_seed: int = 0
) -> tuple[np.ndarray, float]:
    """Renders a scene dict → ((h, w, 3) float64 XYZ, seconds), in passes of `pass_spp` samples
    (seeds `first_seed`, +1, …: the same in every scene, so the scenes see the same paths)
    averaged, which
    bounds a vectorised variant's wavefront. In a vectorised variant a scene whose Python
    texture runs per wavefront renders in wavefront mode, any other symbolically; the scene is
    freed before the next (Dr.Jit refuses to switch modes while a scene of the other mode lives)."""
    import uplift_mitsuba

    if dr.is_jit_v(mi.Float):
        uplift_mitsuba.wavefront_mode(python_texture)
    spp = scene_dict["sensor"]["sampler"]["sample_count"]
    t = time.perf_counter()
    scene = mi.load_dict(scene_dict)
    image = None
    done = 0
    for seed in range(max(1, -(-spp // pass_spp))):
        n = min(pass_spp, spp - done)
        part = np.array(mi.render(scene, seed=first_seed + seed, spp=n), dtype=np.float64)
        image = part * n if image is None else image + part * n
        done += n
    image /= done
    seconds = time.perf_counter() - t
    del scene
    gc.collect()
    return image, seconds


def compare(chart: chart_scene.Chart, images: dict) -> dict:
    """Per light and material: CIEDE2000 of the patch interiors against the measured render."""
    table = {}
    for light in sorted({k[0] for k in images}):
        truth = chart_scene.patch_lab(chart, images[(light, "measured")])
        table[light] = {}
        for material in ("bitmap", "uplift"):
            if (light, material) not in images:
                continue
            lab = chart_scene.patch_lab(chart, images[(light, material)])
            de = np.asarray(uplift.delta_e2000(lab, truth))
            worst = int(np.argmax(de))
            table[light][material] = {
                "avg": float(de.mean()),
                "max": float(de.max()),
                "above_1": float((de > 1.0).mean()),
                "worst": chart.names[worst],
            }
    return table


def to_display(image: np.ndarray, chart: chart_scene.Chart) -> np.ndarray:
    """XYZ render → 8-bit sRGB, white-balanced so the white strip shows as RGB 0.9 (von Kries
    on the sRGB channels), for the picture grid only."""
    _, white = chart_scene.patch_xyz(chart, image)
    rgb = uplift.xyz_to_rgb(image) / uplift.xyz_to_rgb(white)
    return uplift.to_srgb8(np.clip(0.9 * rgb, 0.0, 1.0))


def shrink(image: np.ndarray, width: int) -> np.ndarray:
    """Box-filters an (h, w, 3) linear image by the integer factor that brings it to at most
    `width` pixels wide (the picture grid stays small; the EXRs keep full size)."""
    f = max(1, -(-image.shape[1] // width))
    h, w = (image.shape[0] // f) * f, (image.shape[1] // f) * f
    return image[:h, :w].reshape(h // f, f, w // f, f, 3).mean(axis=(1, 3))


def picture_grid(chart, images: dict, lights, path: str, gap: int = 6, width: int = 340) -> None:
    """Writes the lights × materials grid of renders as one PNG, each tile at most `width` px."""
    tiles = [[to_display(shrink(images[(l, m)], width), chart) for m in MATERIALS] for l in lights]
    h, w = tiles[0][0].shape[:2]
    grid = np.full(
        (len(lights) * (h + gap) - gap, len(MATERIALS) * (w + gap) - gap, 3), 255, np.uint8
    )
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
    patches: int | None,
    lights=chart_scene.LIGHTS,
    out: str | None = None,
    texture_dir: str | None = None,
    filter_type: str = "bilinear",
    lookup: str = "table",
) -> dict:
    """Renders every light × material and returns images, timings, the comparison table and
    the noise (CIEDE2000 between two renders of the measured chart with other seeds)."""
    import uplift_mitsuba

    chart = chart_scene.munsell_chart(patches)
    tdir = chart_scene.ensure_dir(texture_dir or out or HERE)
    texture = chart_scene.write_texture(chart, os.path.join(tdir, "munsell-chart.png"))
    images, seconds, callback = {}, {}, {}
    for light in lights:
        for material in MATERIALS:
            d = chart_scene.scene(
                chart,
                light,
                material,
                texture,
                model_path,
                width,
                spp,
                filter_type=filter_type,
                lookup=lookup,
            )
            uplift_mitsuba.PROFILE.reset()
            per_wavefront = material == "uplift" and lookup == "fetch"
            image, secs = render(d, python_texture=per_wavefront)
            images[(light, material)] = image
            seconds[(light, material)] = secs
            if material == "uplift":
                callback[light] = uplift_mitsuba.PROFILE.snapshot()
            if out:
                bmp = mi.Bitmap(image.astype(np.float32), mi.Bitmap.PixelFormat.XYZ)
                bmp.write(os.path.join(out, f"{light}-{material}.exr"))
    # Noise: the measured chart again under the first light, with seeds the others did not use.
    d = chart_scene.scene(chart, lights[0], "measured", texture, None, width, spp)
    again, _ = render(d, first_seed=1000)
    noise = np.asarray(
        uplift.delta_e2000(
            chart_scene.patch_lab(chart, again),
            chart_scene.patch_lab(chart, images[(lights[0], "measured")]),
        )
    )
    return {
        "noise": {"light": lights[0], "avg": float(noise.mean()), "max": float(noise.max())},
        "chart": chart,
        "images": images,
        "seconds": seconds,
        "callback": callback,
        "table": compare(chart, images),
    }


def print_table(result: dict, lights) -> None:
    """The comparison and the timings, as Markdown tables."""
    table = result["table"]
    print("| light | uplift_bitmap ΔE2000 avg / max / >1 | Mitsuba bitmap ΔE2000 avg / max / >1 |")
    print("|---|---|---|")
    for light in lights:
        u, b = table[light]["uplift"], table[light]["bitmap"]
        print(
            f"| {light} | {u['avg']:.3f} / {u['max']:.3f} / {100 * u['above_1']:.1f}% "
            f"| {b['avg']:.3f} / {b['max']:.3f} / {100 * b['above_1']:.1f}% |"
        )
    print()
    noise = result["noise"]
    print(
        f"noise (the measured chart under {noise['light']}, two sets of seeds): "
        f"ΔE2000 avg {noise['avg']:.3f}, max {noise['max']:.3f}"
    )
    print()
    print("| light | bitmap s | uplift_bitmap s | ratio | in the Python texture s (calls, lanes) |")
    print("|---|---|---|---|---|")
    for light in lights:
        sb = result["seconds"][(light, "bitmap")]
        su = result["seconds"][(light, "uplift")]
        cb = result["callback"].get(light, {})
        print(
            f"| {light} | {sb:.2f} | {su:.2f} | {su / sb:.2f} | {cb.get('seconds', 0):.2f} "
            f"({cb.get('calls', 0)}, {cb.get('lanes', 0)}) |"
        )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--model", help="uplift model file (default: fit the Munsell atlas into --out)")
    p.add_argument("--width", type=int, default=512)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--patches", type=int, default=None, help="chips on the chart (default: all)")
    p.add_argument("--variant", default="llvm_ad_spectral")
    p.add_argument("--lights", default=",".join(chart_scene.LIGHTS))
    p.add_argument("--filter", default="bilinear", choices=("bilinear", "nearest"))
    p.add_argument(
        "--lookup",
        default="table",
        choices=("table", "fetch"),
        help="vectorised variants: the palette table in Dr.Jit, or Fetched.eval per wavefront",
    )
    p.add_argument("--out", default=os.path.join("target", "mitsuba"))
    p.add_argument("--docs", default="docs", help="where the picture grid goes ('' for none)")
    a = p.parse_args()
    try:
        set_variant(a.variant)
    except (ImportError, AttributeError, RuntimeError) as e:
        print(f"variant {a.variant} is not available here ({e}); try --variant scalar_spectral")
        return 2

    out = chart_scene.ensure_dir(a.out)
    model_path = a.model
    if model_path is None:
        model_path = os.path.join(out, "munsell.uplift")
        if not os.path.exists(model_path):
            t = time.perf_counter()
            uplift.fit(atlas="munsell").save(model_path)
            print(f"fitted the Munsell model in {time.perf_counter() - t:.1f} s: {model_path}")
    lights = [l.strip() for l in a.lights.split(",") if l.strip()]
    result = run(
        model_path, a.width, a.spp, a.patches, lights, out, filter_type=a.filter, lookup=a.lookup
    )
    chart = result["chart"]
    print(
        f"{a.variant}, {a.width} px wide, {a.spp} spp, {len(chart.names)} chips, "
        f"filter {a.filter}, lookup {a.lookup}, model {model_path}"
    )
    print_table(result, lights)
    if a.docs:
        path = os.path.join(chart_scene.ensure_dir(a.docs), "mitsuba-chart.png")
        picture_grid(chart, result["images"], lights, path)
        print(f"\npicture grid: {path} (rows {', '.join(lights)}; columns {', '.join(MATERIALS)})")
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(
            {
                "variant": a.variant,
                "width": a.width,
                "spp": a.spp,
                "chips": len(chart.names),
                "lookup": a.lookup,
                "noise": result["noise"],
                "table": result["table"],
                "seconds": {f"{l}-{m}": s for (l, m), s in result["seconds"].items()},
                "callback": result["callback"],
            },
            f,
            indent=2,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
