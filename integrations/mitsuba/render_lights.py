#!/usr/bin/env python3
"""The Munsell chart (materials from `uplift_bitmap`) lit by an RGB area light whose RGB is a
lamp's white, three ways, compared chip by chip in CIEDE2000 with the lamp's true spectrum:

    python render_lights.py                          # F11 and LED-B3, 160 px, 32 spp, 96 chips
    python render_lights.py --width 96 --spp 16 --patches 24 --lamps F11

- `truth`: the area light's radiance is the lamp's measured spectrum (`irregular`);
- `rgb`: Mitsuba's RGB emitter of the lamp's RGB (a smooth spectrum times D65);
- `uplift`: that RGB uplifted by an emission model fitted with the built-in lamps
  (`uplift_emission.uplift_lights`, a `regular` spectrum of the model's answer).

The lamp's RGB is its spectrum's RGB in the model's space, normalised so D65 is (1, 1, 1)
(`EmissionModel.rgb`). The light is a large rectangle behind the orthographic camera, facing the
chart; the grey floor bounces some of it back. CIELAB is taken relative to each render's white
strip, so only the light's spectral shape matters. Writes `<docs>/mitsuba-lights.png` (lamps down;
truth, rgb, uplift across; each white-balanced by its strip) and prints the table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import mitsuba as mi

import uplift

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import chart_scene  # noqa: E402
import render_chart  # noqa: E402

LAMPS = ("F11", "LED-B3")
LIGHTS = ("truth", "rgb", "uplift")


def lamp_rgb(model: "uplift.EmissionModel", lamp: str) -> np.ndarray:
    """The lamp's white: the RGB of its spectrum (D65 = (1, 1, 1)), scaled to a largest channel
    of 1 (the scale does not matter to the comparison)."""
    rgb = np.asarray(model.rgb(np.asarray(uplift.illuminant(lamp), dtype=np.float64)))
    return rgb / rgb.max()


def area_light(rad: dict, centre_y: float) -> dict:
    """A 16 × 16 rectangle at z = 8, behind the camera (z = 5), emitting towards the chart."""
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f()
        .translate([0, centre_y, 8])
        .rotate([1, 0, 0], 180)
        .scale([8, 8, 1]),
        "emitter": {"type": "area", "radiance": rad},
    }


def lit_scene(base: dict, light: str, lamp: str, model) -> dict:
    """The chart scene `base` with its sky replaced by the area light, radiance per `light`."""
    d = dict(base)
    del d["light"]
    centre_y = float(np.array(d["sensor"]["to_world"].matrix)[1][3])
    if light == "truth":
        d["lamp"] = area_light(chart_scene.light_spectrum(lamp), centre_y)
        return d
    d["lamp"] = area_light({"type": "rgb", "value": lamp_rgb(model, lamp).tolist()}, centre_y)
    if light == "uplift":
        import uplift_emission

        d = uplift_emission.uplift_lights(d, model)
    return d


def run(model_path: str, emission, width: int, spp: int, patches: int | None, lamps, tdir: str):
    """Renders lamps × lights; returns the chart, the images and the ΔE2000 table."""
    chart = chart_scene.munsell_chart(patches)
    texture = chart_scene.write_texture(chart, os.path.join(tdir, "munsell-chart.png"))
    base = chart_scene.scene(chart, "D65", "uplift", texture, model_path, width, spp)
    images, seconds, table = {}, {}, {}
    for lamp in lamps:
        for light in LIGHTS:
            image, secs = render_chart.render(lit_scene(base, light, lamp, emission))
            images[(lamp, light)] = image
            seconds[(lamp, light)] = secs
        truth = chart_scene.patch_lab(chart, images[(lamp, "truth")])
        table[lamp] = {}
        for light in ("rgb", "uplift"):
            de = np.asarray(
                uplift.delta_e2000(chart_scene.patch_lab(chart, images[(lamp, light)]), truth)
            )
            table[lamp][light] = {
                "avg": float(de.mean()),
                "max": float(de.max()),
                "worst": chart.names[int(np.argmax(de))],
            }
    return {"chart": chart, "images": images, "seconds": seconds, "table": table}


def picture(chart, images: dict, lamps, path: str, gap: int = 6, width: int = 160) -> None:
    """The lamps × lights grid of renders as one PNG, tiles box-filtered to at most `width` px."""
    tiles = [
        [render_chart.to_display(render_chart.shrink(images[(l, m)], width), chart) for m in LIGHTS]
        for l in lamps
    ]
    h, w = tiles[0][0].shape[:2]
    grid = np.full((len(lamps) * (h + gap) - gap, len(LIGHTS) * (w + gap) - gap, 3), 255, np.uint8)
    for i, row in enumerate(tiles):
        for j, tile in enumerate(row):
            grid[i * (h + gap) : i * (h + gap) + h, j * (w + gap) : j * (w + gap) + w] = tile
    bmp = mi.Bitmap(grid, mi.Bitmap.PixelFormat.RGB)
    bmp.set_srgb_gamma(True)
    bmp.write(path)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--model", help="reflectance model (default: fit the Munsell atlas into --out)")
    p.add_argument("--emission", help="emission model (default: uplift.fit_emission())")
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--spp", type=int, default=32)
    p.add_argument("--patches", type=int, default=96, help="chips on the chart (0: all)")
    p.add_argument("--variant", default="scalar_spectral")
    p.add_argument("--lamps", default=",".join(LAMPS))
    p.add_argument("--out", default=os.path.join("target", "mitsuba"))
    p.add_argument("--docs", default="docs", help="where the picture goes ('' for none)")
    a = p.parse_args()
    render_chart.set_variant(a.variant)
    out = chart_scene.ensure_dir(a.out)
    model_path = a.model or os.path.join(out, "munsell.uplift")
    if not os.path.exists(model_path):
        uplift.fit(atlas="munsell").save(model_path)
    emission = uplift.EmissionModel.load(a.emission) if a.emission else uplift.fit_emission()
    lamps = [l.strip() for l in a.lamps.split(",") if l.strip()]
    t = time.perf_counter()
    result = run(model_path, emission, a.width, a.spp, a.patches or None, lamps, out)
    chart = result["chart"]
    print(
        f"{a.variant}, {a.width} px wide, {a.spp} spp, {len(chart.names)} chips, {time.perf_counter() - t:.0f} s"
    )
    print(
        "| lamp | lamp RGB | Mitsuba RGB emitter ΔE2000 avg / max | uplifted emission avg / max |"
    )
    print("|---|---|---|---|")
    for lamp in lamps:
        r, u = result["table"][lamp]["rgb"], result["table"][lamp]["uplift"]
        rgb = ", ".join(f"{v:.4f}" for v in lamp_rgb(emission, lamp))
        print(
            f"| {lamp} | {rgb} | {r['avg']:.3f} / {r['max']:.3f} | {u['avg']:.2g} / {u['max']:.2g} |"
        )
    if a.docs:
        path = os.path.join(chart_scene.ensure_dir(a.docs), "mitsuba-lights.png")
        picture(chart, result["images"], lamps, path)
        print(f"picture: {path} (rows {', '.join(lamps)}; columns {', '.join(LIGHTS)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
