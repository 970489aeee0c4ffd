"""4096 x 4096 uint8 texture -> (4096, 4096, 81) float32 through the Python package.

python python/bench/texture.py [MODEL]   (default: fits the Munsell model first, ~6 s)
Two textures: uniformly random texels (about 10.6 M distinct colours) and a smooth painted-like
gradient with noise (fewer distinct colours). Times both a fresh output array and `out=` into a
reused one (the difference is the cost of faulting in 5.4 GB of new memory)."""

import sys
import time

import numpy as np

import uplift

model = uplift.Model.load(sys.argv[1]) if len(sys.argv) > 1 else uplift.fit(atlas="munsell")
rng = np.random.default_rng(0)
n = 4096
random = rng.integers(0, 256, (n, n, 3), dtype=np.uint8)
y, x = np.mgrid[0:n, 0:n]
smooth = np.stack(
    [120 + 60 * np.sin(x / 300.0), 90 + 50 * np.cos(y / 250.0), 60 + 40 * np.sin((x + y) / 500.0)],
    axis=-1,
)
smooth = np.clip(smooth + rng.normal(0, 3, smooth.shape), 0, 255).astype(np.uint8)
reused = np.empty((n, n, 81), np.float32)
reused.fill(0.0)
for name, tex in [("random", random), ("smooth", smooth)]:
    distinct = len(np.unique(tex.reshape(-1, 3).view([("", np.uint8)] * 3)))
    t = time.perf_counter()
    out = model.uplift(tex)
    fresh = time.perf_counter() - t
    assert out.shape == (n, n, 81) and out.dtype == np.float32
    del out
    t = time.perf_counter()
    model.uplift(tex, out=reused)
    into = time.perf_counter() - t
    print(f"{name}: {distinct} distinct colours, fresh array {fresh:.2f} s, out= reused {into:.2f} s")
