"""Tests of the emission models in Python: lamps exact, RGB kept at HDR sizes, bad radiance
refused naming the element, the file shared with the CLI."""

import numpy as np
import pytest

import uplift


@pytest.fixture(scope="module")
def lights():
    return uplift.fit_emission()


def test_each_builtin_lamp_comes_back_at_its_rgb(lights):
    for name in ["A", "D65", "F11", "LED-B3"]:
        spd = uplift.illuminant(name)
        rgb = np.array(lights.rgb(spd))
        got = lights.spectrum(rgb * 10.0)
        assert got.shape == (81,) and got.dtype == np.float64
        assert np.max(np.abs(got - spd * 10.0)) <= 1e-3 * spd.max() * 10.0, name
        assert name in lights.lamp_names


def test_rgb_round_trips_at_hdr_sizes_and_stays_non_negative(lights):
    rng = np.random.default_rng(5)
    rgb = rng.random((64, 32, 3)) * 10.0 ** rng.uniform(-3, 6, (64, 32, 1))
    s = lights.spectrum(rgb)
    assert s.shape == (64, 32, 81)
    assert (s >= 0).all()
    back = np.array([lights.rgb(row) for row in s.reshape(-1, 81)]).reshape(rgb.shape)
    assert np.allclose(back, rgb, rtol=1e-9, atol=1e-12 * rgb.max())
    at = lights.eval(rgb[0, :2], [380.0, 552.5, 780.0])
    assert at.shape == (2, 3)
    assert np.allclose(at[:, 0], s[0, :2, 0]) and np.allclose(at[:, 2], s[0, :2, 80])
    assert np.allclose(at[:, 1], (s[0, :2, 34] + s[0, :2, 35]) / 2)


@pytest.mark.parametrize(
    "bad, word",
    [((0, 0, 0), "zero"), ((1, -1, 1), "negative"), ((np.nan, 1, 1), "NaN"), ((np.inf, 1, 1), "infinite")],
)
def test_no_radiance_is_refused_naming_the_element(lights, bad, word):
    rgb = np.ones((2, 3, 3))
    rgb[1, 2] = bad
    with pytest.raises(ValueError, match=r"rgb\[1, 2\].*" + word):
        lights.spectrum(rgb)


def test_blend_names_the_lamp_and_the_file_round_trips(lights, tmp_path):
    b = lights.blend(lights.rgb(uplift.illuminant("F11")))
    assert "F11" in b["vertices"] and max(b["weights"]) == pytest.approx(1.0)
    path = tmp_path / "lights.uplift"
    assert lights.save(path) > 0
    again = uplift.EmissionModel.load(path)
    rgb = np.array([[0.3, 0.5, 0.2], [2e5, 1e5, 3e5]])
    assert np.array_equal(again.spectrum(rgb), lights.spectrum(rgb))
    two = uplift.fit_emission(["F11", "LED-B3"], gamut="acescg")
    assert two.lamp_names == ["F11", "LED-B3"] and two.gamut == "acescg"
    with pytest.raises(ValueError, match="not a built-in lamp"):
        uplift.fit_emission("F99")
