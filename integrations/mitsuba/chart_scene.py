"""The Munsell chart scene, written once: the chart as an 8-bit sRGB texture, the lights, and the
three versions of the chart's material (Mitsuba's `bitmap`, `uplift_bitmap`, measured spectra).

The chart is a grid of Munsell chips on a grey card (reflectance 0.18), hung on a grey wall
(0.5) above a grey floor (0.3). Below the chips a perfect white strip (reflectance 1, the same in
every version) gives each render its white for CIELAB. The light is a uniform sky of the light's
spectrum (Mitsuba's `constant` emitter with an `irregular` spectrum); the floor bounces some of it
back up, so the chart sees direct and grey-reflected light. An orthographic camera looks straight
at the chart, so patch `k` covers the same pixels in every version.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import mitsuba as mi

import uplift

# Texels per patch side and of the grey border between patches.
PATCH = 12
BORDER = 4
# The grey card between the patches: a flat 0.18 reflectance, and the texel that encodes it.
CARD = 0.18
# The white strip's height, in patch rows.
WHITE_ROWS = 1
# Lights of the comparison: canonical names of the package's illuminants.
LIGHTS = ("D65", "F11", "LED-B3")


@dataclasses.dataclass
class Chart:
    """The chips on the chart, in patch order (row-major from the top left)."""

    names: list[str]
    spectra: np.ndarray  # (n, 81) measured reflectance, float64
    texels: np.ndarray  # (n, 3) uint8 sRGB texels of the chips
    cols: int
    rows: int

    @property
    def texture_size(self) -> tuple[int, int]:
        """(width, height) of the chart texture in texels."""
        return (
            self.cols * (PATCH + BORDER) + BORDER,
            self.rows * (PATCH + BORDER) + BORDER,
        )

    def patch_box(self, k: int, width: int, height: int, inset: float = 0.2) -> tuple[slice, slice]:
        """Pixel rows and columns of patch `k`'s interior in a render of the chart area that is
        `width` × `height` pixels, leaving `inset` of the patch on each side."""
        tw, th = self.texture_size
        r, c = divmod(k, self.cols)
        x0 = BORDER + c * (PATCH + BORDER)
        y0 = BORDER + r * (PATCH + BORDER)
        sx, sy = width / tw, height / th
        a = inset * PATCH
        return (
            slice(int(np.ceil((y0 + a) * sy)), int(np.floor((y0 + PATCH - a) * sy))),
            slice(int(np.ceil((x0 + a) * sx)), int(np.floor((x0 + PATCH - a) * sx))),
        )


def munsell_chart(count: int | None = None) -> Chart:
    """The Munsell chips inside the sRGB gamut (all 1,231, or `count` spread evenly over the
    atlas order, which runs through hue, value and chroma)."""
    data = uplift.atlas("munsell")
    spectra = np.asarray(data["spectra"])
    rgb = uplift.reflectance_rgb(spectra)
    inside = np.flatnonzero(np.all((rgb >= 0.0) & (rgb <= 1.0), axis=1))
    if count is not None:
        if not 1 <= count <= len(inside):
            raise ValueError(f"count {count}: the chart holds 1 to {len(inside)} chips")
        inside = inside[np.round(np.linspace(0, len(inside) - 1, count)).astype(int)]
    n = len(inside)
    cols = int(np.ceil(np.sqrt(n * 1.25)))
    rows = int(np.ceil(n / cols))
    return Chart(
        names=[data["names"][i] for i in inside],
        spectra=spectra[inside],
        texels=uplift.to_srgb8(rgb[inside]),
        cols=cols,
        rows=rows,
    )


def chart_texture(chart: Chart) -> np.ndarray:
    """The chart as an (h, w, 3) uint8 sRGB image: patches on the grey card."""
    tw, th = chart.texture_size
    card = uplift.to_srgb8(np.full(3, CARD))
    image = np.empty((th, tw, 3), np.uint8)
    image[:] = card
    for k, texel in enumerate(chart.texels):
        r, c = divmod(k, chart.cols)
        y = BORDER + r * (PATCH + BORDER)
        x = BORDER + c * (PATCH + BORDER)
        image[y : y + PATCH, x : x + PATCH] = texel
    return image


def write_texture(chart: Chart, path: str) -> str:
    """Writes the chart texture as an 8-bit sRGB PNG; returns the path."""
    image = chart_texture(chart)
    bmp = mi.Bitmap(image, mi.Bitmap.PixelFormat.RGB)
    bmp.set_srgb_gamma(True)
    bmp.write(path)
    return path


def _irregular(values: np.ndarray) -> dict:
    """A Mitsuba `irregular` spectrum on the package's 5 nm grid (380-780 nm)."""
    wl = np.arange(380.0, 781.0, 5.0)
    return {
        "type": "irregular",
        "wavelengths": ", ".join(f"{w:g}" for w in wl),
        "values": ", ".join(f"{v:.6g}" for v in values),
    }


def light_spectrum(name: str) -> dict:
    """The light `name` (a package illuminant) scaled to a peak of 1: CIELAB is taken relative
    to each render's own white strip, so only the spectrum's shape matters."""
    spd = np.asarray(uplift.illuminant(name), dtype=np.float64)
    return _irregular(spd / spd.max())


def _rectangle(cx: float, cy: float, z: float, sx: float, sy: float, bsdf: dict) -> dict:
    """An axis-aligned rectangle facing +z, centred at (cx, cy, z), half-sizes sx, sy."""
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f().translate([cx, cy, z]).scale([sx, sy, 1.0]),
        "bsdf": bsdf,
    }


def _textured(half_w: float, half_h: float, bsdf: dict) -> dict:
    """The chart rectangle for a texture: Mitsuba's bitmaps put texel row 0 at v = 0, which a
    rectangle has at its bottom edge; mirrored in y, the texture's first row is at the top, as
    the image is viewed (and as the measured patches are laid out)."""
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f().scale([half_w, -half_h, 1.0]),
        "bsdf": bsdf,
    }


def _diffuse(reflectance) -> dict:
    return {"type": "diffuse", "reflectance": reflectance}


def scene(
    chart: Chart,
    light: str,
    material: str,
    texture_path: str,
    model_path: str | None = None,
    width: int = 512,
    spp: int = 64,
    seed: int = 0,
    filter_type: str = "bilinear",
    lookup: str = "table",
    floor: bool = True,
    integrator: dict | None = None,
    sampler: str = "independent",
) -> dict:
    """The scene dict: `material` is `bitmap` (Mitsuba's own uplift), `uplift` (`uplift_bitmap`
    with the model at `model_path`) or `measured` (each chip's spectrum as an `irregular`).
    Without the `floor`, every point of the chart sees the same uniform sky, so the white strip's
    light is exactly each patch's (for comparisons with colours computed from spectra).
    `integrator` replaces the default path tracer (3 bounces); `sampler` names Mitsuba's
    sampler."""
    tw, th = chart.texture_size
    # World units: the chart spans x in [-1, 1]; the white strip sits under it.
    half_w = 1.0
    half_h = th / tw
    # In world units a texel is 2 * half_w / tw wide: the strip is WHITE_ROWS patch rows tall,
    # as chart_pixels measures it.
    strip = WHITE_ROWS * (PATCH + BORDER) * 2 * half_w / tw
    top, bottom = half_h, -half_h - strip
    height = int(round(width * (top - bottom) / (2 * half_w)))
    shapes: dict[str, dict] = {}
    if material == "bitmap":
        tex = {"type": "bitmap", "filename": texture_path, "filter_type": filter_type}
        shapes["chart"] = _textured(half_w, half_h, _diffuse(tex))
    elif material == "uplift":
        if model_path is None:
            raise ValueError("the uplift material needs a model file")
        tex = {
            "type": "uplift_bitmap",
            "filename": texture_path,
            "model": model_path,
            "filter_type": filter_type,
            "lookup": lookup,
        }
        shapes["chart"] = _textured(half_w, half_h, _diffuse(tex))
    elif material == "measured":
        shapes["card"] = _rectangle(0, 0, 0, half_w, half_h, _diffuse(CARD))
        unit = 2 * half_w / tw
        for k, spectrum in enumerate(chart.spectra):
            r, c = divmod(k, chart.cols)
            x0 = -half_w + (BORDER + c * (PATCH + BORDER)) * unit
            y0 = half_h - (BORDER + r * (PATCH + BORDER)) * unit
            s = PATCH * unit / 2
            # Just in front of the card, so the patch and not the card is seen.
            shapes[f"chip{k:04d}"] = _rectangle(
                x0 + s, y0 - s, 1e-4, s, s, _diffuse(_irregular(np.clip(spectrum, 0, 1)))
            )
    else:
        raise ValueError(f"material {material!r}: use bitmap, uplift or measured")
    shapes["white"] = _rectangle(0, -half_h - strip / 2, 0, half_w, strip / 2, _diffuse(1.0))
    shapes["wall"] = _rectangle(0, 0, -0.05, 6, 6, _diffuse(0.5))
    if floor:
        shapes["floor"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f()
            .translate([0, bottom - 0.3, 3])
            .rotate([1, 0, 0], -90)
            .scale([6, 3, 1]),
            "bsdf": _diffuse(0.3),
        }
    centre_y = 0.5 * (top + bottom)
    return {
        "type": "scene",
        "integrator": integrator or {"type": "path", "max_depth": 3},
        "sensor": {
            "type": "orthographic",
            "to_world": mi.ScalarTransform4f()
            .look_at(origin=[0, centre_y, 5], target=[0, centre_y, 0], up=[0, 1, 0])
            .scale([half_w, half_w, 1]),
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "pixel_format": "xyz",
                "rfilter": {"type": "box"},
            },
            "sampler": {"type": sampler, "sample_count": spp, "seed": seed},
        },
        "light": {"type": "constant", "radiance": light_spectrum(light)},
        **shapes,
    }


def chart_pixels(chart: Chart, image: np.ndarray) -> tuple[int, int, int]:
    """(chart rows in pixels, white strip start row, end row) of a render of `scene`."""
    tw, th = chart.texture_size
    height = image.shape[0]
    total = th + WHITE_ROWS * (PATCH + BORDER)
    chart_rows = int(round(height * th / total))
    return chart_rows, chart_rows, height


def patch_xyz(chart: Chart, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean XYZ of every patch's interior, (n, 3), and of the white strip's interior, (3,)."""
    chart_rows, w0, w1 = chart_pixels(chart, image)
    width = image.shape[1]
    xyz = np.empty((len(chart.texels), 3))
    for k in range(len(chart.texels)):
        rows, cols = chart.patch_box(k, width, chart_rows)
        xyz[k] = image[rows, cols].reshape(-1, 3).mean(axis=0)
    band = (w1 - w0) // 4
    white = image[w0 + band : w1 - band, width // 10 : width - width // 10].reshape(-1, 3)
    return xyz, white.mean(axis=0)


def patch_lab(chart: Chart, image: np.ndarray) -> np.ndarray:
    """CIELAB of every patch interior relative to the render's white strip, (n, 3)."""
    xyz, white = patch_xyz(chart, image)
    return uplift.xyz_to_lab(xyz, white)


def ensure_dir(path: str) -> str:
    """Creates `path` (and parents) when missing; returns it."""
    os.makedirs(path, exist_ok=True)
    return path
