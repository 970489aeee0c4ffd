"""Mitsuba 3 texture plugin `uplift_bitmap`: an RGB texture uplifted by an uplift model.

    import mitsuba as mi
    mi.set_variant("scalar_spectral")          # or llvm_ad_spectral, see wavefront_mode()
    import uplift_mitsuba
    uplift_mitsuba.register()
    {"type": "uplift_bitmap", "filename": "chart.png", "model": "munsell.uplift",
     "encoding": "srgb", "filter_type": "bilinear"}

At load the plugin reads the texture, finds its distinct texels and looks each up once in the
model (`Model.fetch`, rgb2spec's fetch). `eval(si)` finds the texel(s) under `si.uv` and evaluates
their fetched spectra at the path's sampled wavelengths (`Fetched.eval`), so every wavelength a
path carries gets the model's value there, as a built-in spectral texture would.

Properties:
- `filename`: the RGB texture (PNG, JPEG, EXR, ... anything `mi.Bitmap` reads). 8-bit textures
  are looked up as 8-bit sRGB texels (a texel that is a constraint's rounded RGB comes back in that
  constraint's metameric family); float textures as linear RGB unless `encoding` says otherwise.
- `model`: an uplift model file (`uplift fit --out`), or `model_object` an `uplift.Model`.
- `encoding`: `srgb` (default for 8-bit files) or `linear` (default for float files).
- `filter_type`: `bilinear` (default) or `nearest`, as Mitsuba's `bitmap`; bilinear filtering
  blends the four texels' spectra (not their RGB), as Mitsuba's `bitmap` does in spectral variants.
- `wrap_mode`: `repeat` (default) or `clamp`.

In vectorised variants (`llvm_ad_*`) the callback must see evaluated arrays, so call
`wavefront_mode()` after `mi.set_variant` (it turns Dr.Jit's symbolic calls and loops off).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import mitsuba as mi
import drjit as dr

import uplift

__all__ = ["UpliftBitmap", "PROFILE", "register", "wavefront_mode", "read_texture"]


class Profile:
    """Time spent in `uplift_bitmap`'s callbacks, over every instance, since `reset()`."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Zeroes the counters."""
        self.seconds = 0.0
        self.calls = 0
        self.lanes = 0

    def snapshot(self) -> dict:
        """The counters as a dict."""
        return {"seconds": self.seconds, "calls": self.calls, "lanes": self.lanes}


PROFILE = Profile()

# Rec. 709 / sRGB luminance weights (Y of linear sRGB), as Mitsuba's `luminance()`.
_LUMINANCE = np.array([0.212671, 0.715160, 0.072169])


def wavefront_mode(on: bool = True) -> None:
    """Lets a Python texture see whole evaluated wavefronts in vectorised variants (on), or
    restores Dr.Jit's symbolic calls and loops (off), which scenes without a Python texture
    render faster with (a scene of many BSDFs is one dispatch instead of one kernel per BSDF)."""
    dr.set_flag(dr.JitFlag.SymbolicCalls, not on)
    dr.set_flag(dr.JitFlag.SymbolicLoops, not on)


def read_texture(filename: str) -> tuple[np.ndarray, bool]:
    """An image file -> ((h, w, 3) uint8 or float32 RGB, is_8bit). Alpha is dropped; grey is
    repeated into three channels."""
    bmp = mi.Bitmap(filename)
    a = np.array(bmp, copy=False)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    elif a.shape[2] >= 4:
        a = a[:, :, :3]
    elif a.shape[2] != 3:
        raise ValueError(f"{filename}: {a.shape[2]} channels; uplift_bitmap needs RGB")
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a), True
    if a.dtype == np.uint16:
        return np.ascontiguousarray(a.astype(np.float32) / 65535.0), False
    return np.ascontiguousarray(a.astype(np.float32)), False


_MODELS: dict = {}


def load_model(path: str) -> "uplift.Model":
    """`uplift.Model.load`, once per file version: loading rebuilds the model's vertex cache
    (seconds for an atlas model), and a scene may be loaded many times in one process."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_mtime_ns, st.st_size)
    if key not in _MODELS:
        _MODELS.clear()
        _MODELS[key] = uplift.Model.load(path)
    return _MODELS[key]


class UpliftBitmap(mi.Texture):
    """A spectral texture: the model's uplift of an RGB texture (see the module docstring)."""

    def __init__(self, props: mi.Properties):
        mi.Texture.__init__(self, props)
        filename = str(props["filename"])
        if "model_object" in props:
            model = props["model_object"]
        elif "model" in props:
            model = load_model(str(props["model"]))
        else:
            raise ValueError("uplift_bitmap needs a model file ('model')")
        texels, eight_bit = read_texture(filename)
        encoding = props.get("encoding", "srgb" if eight_bit else "linear")
        self.filter = props.get("filter_type", "bilinear")
        if self.filter not in ("bilinear", "nearest"):
            raise ValueError(f"filter_type {self.filter!r}: use bilinear or nearest")
        self.wrap = props.get("wrap_mode", "repeat")
        if self.wrap not in ("repeat", "clamp"):
            raise ValueError(f"wrap_mode {self.wrap!r}: use repeat or clamp")
        self.vectorised = dr.is_jit_v(mi.Float)
        self.height, self.width = texels.shape[:2]
        flat = texels.reshape(-1, 3)
        palette, inverse = np.unique(flat, axis=0, return_inverse=True)
        self.index = inverse.reshape(-1).astype(np.int64)
        self.fetched = model.fetch(palette, encoding=encoding)
        # mean(): the texture's average reflectance over texels and the 81 samples; eval_1: the
        # texel's luminance (Y of the linear RGB its spectrum reproduces), as Mitsuba's bitmap.
        grid = self.fetched.eval(model.wavelengths.astype(np.float32))
        counts = np.bincount(self.index, minlength=len(palette))
        self._mean = float((grid.mean(axis=1) * counts).sum() / counts.sum())
        self.luminance = (uplift.reflectance_rgb(grid) @ _LUMINANCE).astype(np.float32)
        # Plain lists for the scalar path (indexing a list is cheaper than a numpy element).
        self.index_list = self.index.tolist()
        self.luminance_list = self.luminance.tolist()
        # How a vectorised variant evaluates: "table" (default) gathers from the palette's
        # spectra on the model's 5 nm grid in Dr.Jit, so the texture traces into Mitsuba's
        # kernels like a built-in one; "fetch" calls Fetched.eval on each evaluated wavefront
        # (needs wavefront_mode()). Both give the model's values: eval interpolates linearly
        # between the 5 nm samples of the blended corners, which is the interpolation of the
        # blended grid.
        self.lookup = props.get("lookup", "table")
        if self.lookup not in ("table", "fetch"):
            raise ValueError(f"lookup {self.lookup!r}: use table or fetch")
        if self.vectorised:
            self.table = mi.Float(grid.astype(np.float32).ravel())
            self.table_index = mi.UInt32(self.index.astype(np.uint32))
            self.table_luminance = mi.Float(self.luminance)

    # -- texel addressing -------------------------------------------------------------------

    def _wrap(self, i: np.ndarray, n: int) -> np.ndarray:
        return np.mod(i, n) if self.wrap == "repeat" else np.clip(i, 0, n - 1)

    def _taps(self, si) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Palette rows and weights of the texels under `si.uv` (1 tap nearest, 4 bilinear)."""
        uv = np.nan_to_num(np.array(si.uv, dtype=np.float64).reshape(2, -1))
        x = uv[0] * self.width
        y = uv[1] * self.height
        if self.filter == "nearest":
            col = self._wrap(np.floor(x).astype(np.int64), self.width)
            row = self._wrap(np.floor(y).astype(np.int64), self.height)
            return [self.index[row * self.width + col]], [np.ones_like(x)]
        x -= 0.5
        y -= 0.5
        x0 = np.floor(x)
        y0 = np.floor(y)
        fx = x - x0
        fy = y - y0
        c0 = self._wrap(x0.astype(np.int64), self.width)
        c1 = self._wrap(x0.astype(np.int64) + 1, self.width)
        r0 = self._wrap(y0.astype(np.int64), self.height)
        r1 = self._wrap(y0.astype(np.int64) + 1, self.height)
        rows = [
            self.index[r0 * self.width + c0],
            self.index[r0 * self.width + c1],
            self.index[r1 * self.width + c0],
            self.index[r1 * self.width + c1],
        ]
        weights = [(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]
        return rows, weights

    def _taps_scalar(self, u: float, v: float) -> tuple[list[int], list[float]]:
        """`_taps` for one point, in plain Python (a scalar variant calls once per shading point,
        where numpy's per-call cost would dominate)."""
        w, h, index = self.width, self.height, self.index_list
        wrap = (lambda i, n: i % n) if self.wrap == "repeat" else (lambda i, n: min(max(i, 0), n - 1))
        if u != u or v != v:  # NaN
            u = v = 0.0
        if self.filter == "nearest":
            return [index[wrap(math.floor(v * h), h) * w + wrap(math.floor(u * w), w)]], [1.0]
        x = u * w - 0.5
        y = v * h - 0.5
        x0 = math.floor(x)
        y0 = math.floor(y)
        fx = x - x0
        fy = y - y0
        c0, c1 = wrap(x0, w), wrap(x0 + 1, w)
        r0, r1 = wrap(y0, h) * w, wrap(y0 + 1, h) * w
        rows = [index[r0 + c0], index[r0 + c1], index[r1 + c0], index[r1 + c1]]
        return rows, [(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]

    def _wrap_jit(self, i, n: int):
        if self.wrap == "repeat":
            return i - n * dr.floor(i / n)
        return dr.clip(i, 0, n - 1)

    def _taps_jit(self, si, active):
        """`_taps` in Dr.Jit (traced, no Python at render time): palette rows (UInt32) and weights."""
        uv = si.uv
        rows_of = lambda x, y: dr.gather(  # noqa: E731
            mi.UInt32,
            self.table_index,
            mi.UInt32(self._wrap_jit(y, self.height)) * self.width
            + mi.UInt32(self._wrap_jit(x, self.width)),
            active,
        )
        if self.filter == "nearest":
            return [rows_of(dr.floor(uv.x * self.width), dr.floor(uv.y * self.height))], [mi.Float(1.0)]
        x = uv.x * self.width - 0.5
        y = uv.y * self.height - 0.5
        x0 = dr.floor(x)
        y0 = dr.floor(y)
        fx = x - x0
        fy = y - y0
        rows = [rows_of(x0, y0), rows_of(x0 + 1, y0), rows_of(x0, y0 + 1), rows_of(x0 + 1, y0 + 1)]
        return rows, [(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]

    def _eval_table(self, si, active):
        """The 4 sampled wavelengths from the palette table: per tap, linear between the two
        5 nm samples around each wavelength (clamped to 380-780 nm, as Fetched.eval)."""
        rows, weights = self._taps_jit(si, active)
        n = uplift.SAMPLES
        out = []
        for k in range(4):
            p = dr.clip((si.wavelengths[k] - 380.0) / 5.0, 0.0, n - 1.0)
            i = dr.minimum(mi.UInt32(p), n - 2)
            f = p - mi.Float(i)
            v = mi.Float(0.0)
            for r, w in zip(rows, weights):
                at = r * n + i
                lo = dr.gather(mi.Float, self.table, at, active)
                hi = dr.gather(mi.Float, self.table, at + 1, active)
                v += w * dr.lerp(lo, hi, f)
            out.append(v)
        return mi.UnpolarizedSpectrum(*out)

    # -- mi.Texture --------------------------------------------------------------------------

    def eval(self, si, active=True):
        start = time.perf_counter()
        if not self.vectorised:
            rows, weights = self._taps_scalar(si.uv[0], si.uv[1])
            wl = si.wavelengths
            value = self.fetched.blend(rows, weights, [wl[0], wl[1], wl[2], wl[3]])
            result = mi.UnpolarizedSpectrum(*value)
            PROFILE.seconds += time.perf_counter() - start
            PROFILE.calls += 1
            PROFILE.lanes += 1
            return result
        if self.lookup == "table":
            return self._eval_table(si, active)
        wavelengths = np.array(si.wavelengths, dtype=np.float32).reshape(4, -1).T
        rows, weights = self._taps(si)
        value = np.zeros(wavelengths.shape, dtype=np.float64)
        for r, w in zip(rows, weights):
            value += w[:, None] * self.fetched.eval(wavelengths, index=r)
        result = mi.UnpolarizedSpectrum(value.T.astype(np.float32))
        PROFILE.seconds += time.perf_counter() - start
        PROFILE.calls += 1
        PROFILE.lanes += value.shape[0]
        return result

    def eval_1(self, si, active=True):
        if not self.vectorised:
            rows, weights = self._taps_scalar(si.uv[0], si.uv[1])
            return float(sum(w * self.luminance_list[r] for r, w in zip(rows, weights)))
        if self.lookup == "table":
            rows, weights = self._taps_jit(si, active)
            return sum(w * dr.gather(mi.Float, self.table_luminance, r, active) for r, w in zip(rows, weights))
        rows, weights = self._taps(si)
        y = sum(w * self.luminance[r] for r, w in zip(rows, weights))
        return mi.Float(y.astype(np.float32))

    def mean(self):
        return self._mean

    def resolution(self):
        return mi.ScalarVector2i(self.width, self.height)

    def is_spatially_varying(self):
        return True

    def traverse(self, callback):
        pass

    def to_string(self):
        return (
            f"UpliftBitmap[{self.width}x{self.height}, {len(self.fetched)} distinct texels, "
            f"filter={self.filter}]"
        )


def register() -> None:
    """Registers `uplift_bitmap` with Mitsuba (call after `mi.set_variant`)."""
    mi.register_texture("uplift_bitmap", lambda props: UpliftBitmap(props))
