#!/usr/bin/env python3
"""Checks `uplift_bitmap` in a vectorised variant (default `llvm_ad_spectral`): its two lookups
(the Dr.Jit palette table and Fetched.eval per wavefront) against the model's own eval, at random
points and wavelengths, nearest and bilinear. Exits 0 when they agree, 1 when not, 3 when the
variant cannot run here (no LLVM library). Run by test_mitsuba.py in its own process.

    python check_vectorised.py MODEL [VARIANT]
"""

from __future__ import annotations

import os
import sys
import tempfile

import numpy as np
import mitsuba as mi

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def main() -> int:
    model_path = sys.argv[1]
    variant = sys.argv[2] if len(sys.argv) > 2 else "llvm_ad_spectral"
    try:
        mi.set_variant(variant)
        mi.Float([1.0, 2.0]).numpy()  # the JIT backend starts on first use
    except Exception as e:  # noqa: BLE001  (any failure to start the backend means: cannot run)
        print(f"variant {variant} cannot run here: {e}")
        return 3
    import uplift
    import chart_scene
    import uplift_mitsuba

    uplift_mitsuba.register()
    model = uplift.Model.load(model_path)
    chart = chart_scene.munsell_chart(24)
    png = chart_scene.write_texture(chart, os.path.join(tempfile.mkdtemp(), "chart.png"))
    texels = chart_scene.chart_texture(chart)
    h, w = texels.shape[:2]
    rng = np.random.default_rng(11)
    n = 4096
    uv = rng.random((n, 2))
    wl = rng.uniform(360.0, 830.0, (n, 4)).astype(np.float32)
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32))
    si.wavelengths = mi.Spectrum(wl.T)
    bad = 0
    for filt in ("nearest", "bilinear"):
        # What the texture must give: the model's eval at each tap's texel, blended.
        x = uv[:, 0] * w
        y = uv[:, 1] * h
        if filt == "nearest":
            taps = [(np.floor(y).astype(int) % h, np.floor(x).astype(int) % w, np.ones(n))]
        else:
            x0, y0 = np.floor(x - 0.5), np.floor(y - 0.5)
            fx, fy = x - 0.5 - x0, y - 0.5 - y0
            x0, y0 = x0.astype(int), y0.astype(int)
            taps = [
                (y0 % h, x0 % w, (1 - fx) * (1 - fy)),
                (y0 % h, (x0 + 1) % w, fx * (1 - fy)),
                ((y0 + 1) % h, x0 % w, (1 - fx) * fy),
                ((y0 + 1) % h, (x0 + 1) % w, fx * fy),
            ]
        want = np.zeros((n, 4))
        for r, c, wt in taps:
            spectra = model.uplift(texels[r, c], encoding="srgb8")
            for k in range(4):
                want[:, k] += wt * np.array(
                    [np.interp(wl[j, k], model.wavelengths, spectra[j]) for j in range(n)]
                )
        for lookup in ("table", "fetch"):
            uplift_mitsuba.wavefront_mode(lookup == "fetch")
            tex = mi.load_dict(
                {
                    "type": "uplift_bitmap",
                    "filename": png,
                    "model": model_path,
                    "filter_type": filt,
                    "lookup": lookup,
                }
            )
            got = np.array(tex.eval(si)).reshape(4, n).T
            err = np.abs(got - want).max()
            print(f"{variant} {filt} {lookup}: max |texture - model| = {err:.2e}")
            if not err < 1e-5:
                bad += 1
            del tex
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
