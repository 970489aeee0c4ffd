"""Mitsuba 3 lights uplifted by an emission model (`uplift_emission.py`), in `scalar_spectral`:
the spectrum Mitsuba is handed is the model's, at Mitsuba's scale; scene dicts are rewritten
where they hold RGB emitters and nowhere else; a tiny chart render under F11's RGB is lit and
close to the lamp's true spectrum where Mitsuba's RGB emitter is not.

Run: `python -m pytest integrations/mitsuba` (`.ci/run mitsuba`).
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
mi.set_variant("scalar_spectral")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import uplift  # noqa: E402
import render_lights  # noqa: E402
import uplift_emission  # noqa: E402
import uplift_mitsuba  # noqa: E402

uplift_mitsuba.register()
uplift_emission.register()

WAVELENGTHS = [412.5, 500.0, 587.3, 690.0]


@pytest.fixture(scope="module")
def lights():
    return uplift.fit_emission()


def at(wavelengths) -> "mi.SurfaceInteraction3f":
    si = mi.SurfaceInteraction3f()
    si.wavelengths = mi.Spectrum(*wavelengths)
    return si


def test_the_emitter_gets_the_models_spectrum_at_mitsubas_scale(lights):
    rgb = lights.rgb(uplift.illuminant("F11")) * np.array(3.0)
    d = uplift_emission.radiance(lights, rgb)
    assert d["type"] == "regular"
    values = np.array([float(v) for v in d["values"].split(",")])
    want = lights.spectrum(rgb) * mi.MI_CIE_D65_NORMALIZATION
    np.testing.assert_allclose(values, want, rtol=1e-8)
    # Between samples Mitsuba interpolates as the model does (linearly).
    emitter = mi.load_dict({"type": "constant", "radiance": d})
    got = np.array(emitter.eval(at(WAVELENGTHS)))
    want = lights.eval(rgb, WAVELENGTHS) * mi.MI_CIE_D65_NORMALIZATION
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_white_is_as_bright_as_mitsubas_rgb_white(lights):
    # The model answers D65 (a built-in lamp) for (1, 1, 1); Mitsuba's `d65` is its RGB white.
    ours = mi.load_dict(
        {"type": "constant", "radiance": uplift_emission.radiance(lights, [1, 1, 1])}
    )
    d65 = mi.load_dict({"type": "d65"})
    wl = [400.0, 500.0, 560.0, 700.0]
    np.testing.assert_allclose(np.array(ours.eval(at(wl))), np.array(d65.eval(at(wl))), rtol=1e-4)


def test_scene_dicts_are_rewritten_at_their_rgb_emitters_only(lights):
    scene = {
        "type": "scene",
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.5, 0.4, 0.3]}},
        "bulb": {
            "type": "point",
            "position": [0, 0, 1],
            "intensity": {"type": "rgb", "value": 2.0},
        },
        "panel": {
            "type": "rectangle",
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [1.0, 0.9, 0.7]}},
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.2, 0.3, 0.4]}},
        },
        "sun": {"type": "directional", "irradiance": {"type": "d65"}},
    }
    out = uplift_emission.uplift_lights(scene, lights)
    assert out["sky"]["radiance"]["type"] == "regular"
    assert out["bulb"]["intensity"] == uplift_emission.radiance(lights, [2.0, 2.0, 2.0])
    assert out["panel"]["emitter"]["radiance"] == uplift_emission.radiance(lights, [1.0, 0.9, 0.7])
    # Reflectances and non-RGB radiance are left alone, and the input dict is not changed.
    assert out["panel"]["bsdf"] == scene["panel"]["bsdf"]
    assert out["sun"] == scene["sun"]
    assert scene["sky"]["radiance"]["type"] == "rgb"
    mi.load_dict(out)  # Mitsuba takes it


def test_bad_radiance_is_a_clear_error(lights):
    bad = {
        "type": "scene",
        "l": {"type": "point", "intensity": {"type": "rgb", "value": [1, -1, 1]}},
    }
    with pytest.raises(ValueError, match="point emitter intensity.*negative"):
        uplift_emission.uplift_lights(bad, lights)
    with pytest.raises(ValueError, match="zero"):
        uplift_emission.radiance(lights, [0, 0, 0])
    with pytest.raises(ValueError, match="3 linear RGB"):
        uplift_emission.radiance(lights, [1, 1])


def test_envmap_texels_get_the_models_spectra(lights, tmp_path):
    rgb = np.array(
        [[[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]], [[5e4, 2e4, 1e4], [0.2, 0.5, 0.9]]], np.float32
    )
    path = str(tmp_path / "sky.exr")
    mi.Bitmap(rgb, mi.Bitmap.PixelFormat.RGB).write(path)
    s = uplift_emission.envmap_spectra(lights, path)
    assert s.shape == (2, 2, 81)
    assert (s[0, 1] == 0).all()
    want = (
        lights.spectrum(rgb.astype(np.float64)[[0, 1, 1], [0, 0, 1]]) * mi.MI_CIE_D65_NORMALIZATION
    )
    np.testing.assert_allclose(s[[0, 1, 1], [0, 0, 1]], want, rtol=1e-12)


def plane_scene(light: dict, integrator: dict, spp: int = 64) -> dict:
    """A grey plane (normal +y) seen from above, lit by `light` alone."""
    return {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=[0, 3, 0.01], target=[0, 0, 0], up=[0, 0, 1]
            ),
            "film": {"type": "hdrfilm", "width": 8, "height": 8, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "plane": {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90),
            "bsdf": {"type": "diffuse", "reflectance": 0.5},
        },
        "light": light,
    }


def test_uplift_envmap_answers_its_texels_spectra_and_samples_consistently(lights, tmp_path):
    rng = np.random.default_rng(3)
    rgb = (rng.random((8, 16, 3)) * 0.3 + 0.05).astype(np.float32)
    rgb[1:3, 2:6] = [4.0, 3.0, 1.5]
    path = str(tmp_path / "sky.exr")
    mi.Bitmap(rgb, mi.Bitmap.PixelFormat.RGB).write(path)
    env = mi.load_dict(
        {"type": "uplift_envmap", "filename": path, "model": _save(lights, tmp_path)}
    )
    # Straight up is row 0; the direction (u, v) = (0.59375, 0.1875) is the centre of texel (1, 9).
    phi, theta = 0.59375 * 2 * np.pi, 0.1875 * np.pi
    d = [np.sin(phi) * np.sin(theta), np.cos(theta), -np.cos(phi) * np.sin(theta)]
    si = at(WAVELENGTHS)
    si.wi = mi.Vector3f(*[-x for x in d])
    want = lights.eval(rgb[1, 9].astype(np.float64), WAVELENGTHS) * mi.MI_CIE_D65_NORMALIZATION
    np.testing.assert_allclose(np.array(env.eval(si)), want, rtol=1e-5)
    # Sampling the map and sampling the BSDF see the same light (pdf and samples agree).
    light = {"type": "uplift_envmap", "filename": path, "model": _save(lights, tmp_path)}
    by_light = np.array(
        mi.render(mi.load_dict(plane_scene(light, {"type": "direct", "bsdf_samples": 0}, 256)))
    )
    by_bsdf = np.array(
        mi.render(mi.load_dict(plane_scene(light, {"type": "direct", "emitter_samples": 0}, 256)))
    )
    assert np.isfinite(by_light).all() and by_light.mean() > 0
    np.testing.assert_allclose(by_light.mean(axis=(0, 1)), by_bsdf.mean(axis=(0, 1)), rtol=0.05)


def test_uniform_uplift_envmap_is_the_constant_emitter_of_its_rgb(lights, tmp_path):
    rgb = np.array([0.9, 0.5, 0.2])
    path = str(tmp_path / "flat.exr")
    mi.Bitmap(np.tile(rgb.astype(np.float32), (4, 8, 1)), mi.Bitmap.PixelFormat.RGB).write(path)
    env = {"type": "uplift_envmap", "filename": path, "model": _save(lights, tmp_path)}
    const = {"type": "constant", "radiance": uplift_emission.radiance(lights, rgb)}
    a = np.array(mi.render(mi.load_dict(plane_scene(env, {"type": "path", "max_depth": 2}))))
    b = np.array(mi.render(mi.load_dict(plane_scene(const, {"type": "path", "max_depth": 2}))))
    np.testing.assert_allclose(a.mean(axis=(0, 1)), b.mean(axis=(0, 1)), rtol=0.03)


def _save(lights, tmp_path) -> str:
    path = tmp_path / "lights.uplift"
    if not path.exists():
        lights.save(path)
    return str(path)


@pytest.fixture(scope="module")
def model_path(tmp_path_factory) -> str:
    path = str(tmp_path_factory.mktemp("model") / "munsell.uplift")
    uplift.fit(atlas="munsell").save(path)
    return path


def test_a_tiny_chart_under_f11s_rgb_is_lit_and_close_to_the_lamp(lights, model_path, tmp_path):
    result = render_lights.run(model_path, lights, 48, 8, 12, ("F11",), str(tmp_path))
    for image in result["images"].values():
        assert np.isfinite(image).all() and image[..., 1].mean() > 0
    f11 = result["table"]["F11"]
    print(f11)
    assert f11["uplift"]["avg"] <= 0.5, f11
    assert f11["rgb"]["avg"] >= 2.0 * max(f11["uplift"]["avg"], 0.1), f11
