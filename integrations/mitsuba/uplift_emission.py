"""Mitsuba 3 lights uplifted by an emission model (`uplift fit --emission`, `uplift.fit_emission`).

    import mitsuba as mi
    mi.set_variant("scalar_spectral")
    import uplift, uplift_emission
    lights = uplift.EmissionModel.load("lights.uplift")
    # one radiance:
    {"type": "point", "intensity": uplift_emission.radiance(lights, [0.9, 1.0, 0.6])}
    # or every RGB emitter radiance of a scene dict at once:
    scene = mi.load_dict(uplift_emission.uplift_lights(scene_dict, lights))

Mitsuba's RGB emitters (`{"type": "rgb", "value": ...}` as the `radiance` of an `area` or
`constant` light, the `intensity` of a `point` or `spot` light, the `irradiance` of a
`directional` one) become in spectral variants a smooth spectrum times D65, whatever the RGB.
`radiance(model, rgb)` is instead the emission model's spectrum of that RGB as a Mitsuba
`regular` spectrum on the model's 5 nm grid (380-780 nm; Mitsuba interpolates linearly between
samples, as `EmissionModel.eval` does, and a `regular` spectrum is zero outside its range, as
the measured lamps' `irregular` spectra are). It is a built-in spectrum, so it works in every
variant (scalar or vectorised) and in Mitsuba's own importance sampling of wavelengths.

Scale: the model gives the space's white light (D65 for sRGB, stored 100 at 560 nm) for RGB
(1, 1, 1); Mitsuba's RGB emitter gives D65 times `MI_CIE_D65_NORMALIZATION` there. `radiance`
multiplies by the same factor, so an uplifted light is as bright as the RGB light it replaces
(same luminance; the same spectrum where the model answers D65).

Environment maps: `envmap_spectra(model, filename)` uplifts every texel of an HDR map with the
model (the `uplift texture --model lights.uplift sky.exr` CLI writes the same as a spectral EXR).
Mitsuba 3's `envmap` reads RGB bitmaps only and uplifts them itself, so it cannot take those
spectra: `register()` adds the emitter `uplift_envmap` (scalar variants), which does:

    {"type": "uplift_envmap", "filename": "sky.exr", "model": "lights.uplift", "scale": 1.0}

It maps directions to texels as Mitsuba's `envmap` does (latitude-longitude, +y up, no
`to_world`), answers each texel's emission spectrum at the path's wavelengths (nearest texel,
linear between the 5 nm samples, zero outside 380-780 nm) and samples directions in proportion to
texel luminance times the texel's solid angle. It has no `sample_ray` (light tracing).
"""

from __future__ import annotations

import copy
import math
import os

import numpy as np
import mitsuba as mi

import uplift

__all__ = [
    "WAVELENGTHS",
    "load_emission",
    "spectrum_values",
    "radiance",
    "uplift_lights",
    "rgb_of",
    "envmap_spectra",
    "UpliftEnvmap",
    "register",
]

# The model's grid: 81 samples, 380-780 nm at 5 nm.
WAVELENGTHS = np.arange(380.0, 781.0, 5.0)
# Emitter plugins and the property that holds their RGB radiance (Mitsuba 3.x names).
EMITTER_PROPERTY = {
    "area": "radiance",
    "constant": "radiance",
    "point": "intensity",
    "spot": "intensity",
    "directional": "irradiance",
}

# Rec. 709 / sRGB luminance weights (Y of linear sRGB), as Mitsuba's `luminance()`.
_LUMINANCE = np.array([0.212671, 0.715160, 0.072169])

_MODELS: dict = {}


def load_emission(path: str) -> "uplift.EmissionModel":
    """`uplift.EmissionModel.load`, once per file version (a scene may be built many times)."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_mtime_ns, st.st_size)
    if key not in _MODELS:
        _MODELS.clear()
        _MODELS[key] = uplift.EmissionModel.load(path)
    return _MODELS[key]


def spectrum_values(model: "uplift.EmissionModel", rgb) -> np.ndarray:
    """The 81 samples Mitsuba gets for linear RGB radiance `rgb`: the model's spectrum times
    Mitsuba's D65 normalisation (ValueError for zero, negative, NaN or infinite radiance)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape != (3,):
        raise ValueError(f"radiance {rgb.tolist()}: need 3 linear RGB values")
    return np.asarray(model.spectrum(rgb), dtype=np.float64) * mi.MI_CIE_D65_NORMALIZATION


def radiance(model: "uplift.EmissionModel", rgb) -> dict:
    """A Mitsuba `regular` spectrum dict: the model's emission spectrum of `rgb` (see above)."""
    values = spectrum_values(model, rgb)
    return {
        "type": "regular",
        "wavelength_min": float(WAVELENGTHS[0]),
        "wavelength_max": float(WAVELENGTHS[-1]),
        "values": ", ".join(f"{v:.9g}" for v in values),
    }


def rgb_of(value) -> np.ndarray | None:
    """The RGB of an emitter property when it is an RGB (`{"type": "rgb", "value": ...}`, or a
    bare 3-vector), else None (spectra, textures and scalars are left as they are)."""
    if isinstance(value, dict):
        if value.get("type") != "rgb":
            return None
        v = np.asarray(value.get("value"), dtype=np.float64).reshape(-1)
        return np.repeat(v, 3) if v.size == 1 else v
    if isinstance(value, (list, tuple, np.ndarray)) and len(value) == 3:
        return np.asarray(value, dtype=np.float64)
    if hasattr(value, "__len__") and not isinstance(value, str) and len(value) == 3:
        return np.asarray([value[0], value[1], value[2]], dtype=np.float64)
    return None


def uplift_lights(scene: dict, model: "uplift.EmissionModel") -> dict:
    """A copy of the scene dict with every RGB radiance of an `area`, `constant`, `point`,
    `spot` or `directional` emitter (at any depth, e.g. a shape's `emitter`) replaced by
    `radiance(model, rgb)`. Other entries are not copied deeply (transforms stay shared)."""

    def walk(d):
        if not isinstance(d, dict):
            return d
        out = dict(d)
        key = EMITTER_PROPERTY.get(d.get("type"))
        if key is not None and key in d:
            rgb = rgb_of(d[key])
            if rgb is not None:
                try:
                    out[key] = radiance(model, rgb)
                except ValueError as e:
                    raise ValueError(f"{d['type']} emitter {key}: {e}") from e
        for k, v in d.items():
            if isinstance(v, dict) and k != key:
                out[k] = walk(v)
        return out

    return walk(copy.copy(scene))


def read_rgb(filename: str) -> np.ndarray:
    """An HDR image (anything `mi.Bitmap` reads) -> (h, w, 3) float64 linear RGB."""
    a = np.array(mi.Bitmap(filename), dtype=np.float64)
    if a.ndim != 3 or a.shape[2] < 3:
        raise ValueError(f"{filename}: need an RGB image, got shape {a.shape}")
    return a[:, :, :3]


def envmap_spectra(model: "uplift.EmissionModel", filename: str) -> np.ndarray:
    """An HDR environment map (linear RGB, anything `mi.Bitmap` reads) -> (h, w, 81) emission
    spectra, one per texel, on the 5 nm grid and Mitsuba's scale; black texels are zero."""
    rgb = read_rgb(filename)
    out = np.zeros(rgb.shape[:2] + (len(WAVELENGTHS),))
    lit = (rgb != 0).any(axis=2)
    if lit.any():
        out[lit] = np.asarray(model.spectrum(rgb[lit])) * mi.MI_CIE_D65_NORMALIZATION
    return out


def _at(table: np.ndarray, wavelengths) -> list:
    """A 5 nm table (81,) at the given wavelengths: linear between samples, zero outside."""
    return np.interp(wavelengths, WAVELENGTHS, table, left=0.0, right=0.0).tolist()


class UpliftEnvmap(mi.Emitter):
    """An environment map whose texels are the emission model's spectra (module docstring)."""

    def __init__(self, props: mi.Properties):
        mi.Emitter.__init__(self, props)
        if "model_object" in props:
            model = props["model_object"]
        elif "model" in props:
            model = load_emission(str(props["model"]))
        else:
            raise ValueError("uplift_envmap needs an emission model file ('model')")
        self.scale = float(props.get("scale", 1.0))
        self.spectra = envmap_spectra(model, str(props["filename"])) * self.scale
        self.height, self.width = self.spectra.shape[:2]
        # Sampling weights: texel luminance (Y of its linear RGB, which its spectrum keeps) times
        # sin(theta), the texel's share of the sphere.
        theta = (np.arange(self.height) + 0.5) / self.height * np.pi
        y = read_rgb(str(props["filename"])) @ _LUMINANCE
        weight = (np.maximum(y, 0) * np.sin(theta)[:, None]).ravel()
        total = weight.sum()
        if not total > 0:
            raise ValueError(f"{props['filename']}: the environment map is black")
        self.prob = weight / total
        self.cdf = np.cumsum(self.prob)
        self.cdf[-1] = 1.0
        self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.SpatiallyVarying
        self.centre = [0.0, 0.0, 0.0]
        self.radius = 1.0

    def set_scene(self, scene):
        sphere = scene.bbox().bounding_sphere()
        self.centre = [float(sphere.center[i]) for i in range(3)]
        self.radius = max(float(sphere.radius), 1e-3)

    # -- directions and texels (Mitsuba's envmap convention) -------------------------------

    def _texel(self, d) -> tuple[int, int, float]:
        """(row, column, sin theta) of direction d (towards the sky)."""
        u = math.atan2(d[0], -d[2]) / (2 * math.pi)
        v = math.acos(min(max(d[1], -1.0), 1.0)) / math.pi
        u -= math.floor(u)
        row = min(int(v * self.height), self.height - 1)
        col = min(int(u * self.width), self.width - 1)
        return row, col, math.sin(v * math.pi)

    def _pdf(self, row: int, col: int, sin_theta: float) -> float:
        if sin_theta <= 0:
            return 0.0
        p = self.prob[row * self.width + col] * self.width * self.height
        return float(p / (2 * math.pi * math.pi * sin_theta))

    def eval(self, si, active=True):
        row, col, _ = self._texel(-si.wi)
        return mi.UnpolarizedSpectrum(*_at(self.spectra[row, col], list(si.wavelengths)))

    def sample_direction(self, it, sample, active=True):
        k = min(int(np.searchsorted(self.cdf, sample[0], side="right")), len(self.cdf) - 1)
        row, col = divmod(k, self.width)
        # Within the texel: v by the rescaled first sample, u by the second.
        lo = self.cdf[k - 1] if k > 0 else 0.0
        f = (sample[0] - lo) / max(self.cdf[k] - lo, 1e-30)
        u = (col + min(max(sample[1], 0.0), 1.0)) / self.width
        v = (row + min(max(f, 0.0), 1.0)) / self.height
        phi, theta = u * 2 * math.pi, v * math.pi
        st = math.sin(theta)
        d = mi.Vector3f(math.sin(phi) * st, math.cos(theta), -math.cos(phi) * st)
        ds = mi.DirectionSample3f()
        ds.d = d
        ds.dist = 2 * self.radius
        ds.p = mi.Point3f(*[float(it.p[i]) + float(d[i]) * ds.dist for i in range(3)])
        ds.n = -d
        ds.uv = mi.Point2f(u, v)
        ds.time = it.time
        ds.delta = False
        ds.emitter = self
        ds.pdf = self._pdf(row, col, st)
        if not ds.pdf > 0:
            return ds, mi.UnpolarizedSpectrum(0.0)
        value = _at(self.spectra[row, col], list(it.wavelengths))
        return ds, mi.UnpolarizedSpectrum(*[x / ds.pdf for x in value])

    def pdf_direction(self, it, ds, active=True):
        return self._pdf(*self._texel(ds.d))

    def eval_direction(self, it, ds, active=True):
        row, col, _ = self._texel(ds.d)
        return mi.UnpolarizedSpectrum(*_at(self.spectra[row, col], list(it.wavelengths)))

    def sample_ray(self, time, sample1, sample2, sample3, active=True):
        raise NotImplementedError("uplift_envmap cannot start light paths (no sample_ray)")

    def bbox(self):
        return mi.BoundingBox3f()

    def traverse(self, callback):
        pass

    def to_string(self):
        return f"UpliftEnvmap[{self.width}x{self.height}]"


def register() -> None:
    """Registers `uplift_envmap` with Mitsuba (call after `mi.set_variant`, scalar variants)."""
    mi.register_emitter("uplift_envmap", lambda props: UpliftEnvmap(props))
