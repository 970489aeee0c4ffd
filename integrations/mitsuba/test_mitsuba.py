"""The Mitsuba 3 integration, in Mitsuba's CPU variant `scalar_spectral`: the plugin against the
model it wraps, and a small chart render against measured spectra.

Run: `python -m pytest integrations/mitsuba` in an environment with mitsuba and the uplift
package (`.ci/run` makes one).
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
import chart_scene  # noqa: E402
import render_chart  # noqa: E402
import uplift_mitsuba  # noqa: E402

uplift_mitsuba.register()


@pytest.fixture(scope="module")
def model_path(tmp_path_factory) -> str:
    path = str(tmp_path_factory.mktemp("model") / "munsell.uplift")
    uplift.fit(atlas="munsell").save(path)
    return path


@pytest.fixture(scope="module")
def chart_png(tmp_path_factory) -> tuple[chart_scene.Chart, str]:
    chart = chart_scene.munsell_chart(24)
    path = str(tmp_path_factory.mktemp("chart") / "chart.png")
    return chart, chart_scene.write_texture(chart, path)


def texture(model_path: str, png: str, **props) -> uplift_mitsuba.UpliftBitmap:
    return mi.load_dict({"type": "uplift_bitmap", "filename": png, "model": model_path, **props})


def interaction(u: float, v: float, wavelengths) -> "mi.SurfaceInteraction3f":
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(u, v)
    si.wavelengths = mi.Spectrum(*wavelengths)
    return si


def test_eval_at_a_patch_is_the_models_spectrum_of_its_texel(model_path, chart_png):
    chart, png = chart_png
    model = uplift.Model.load(model_path)
    tw, th = chart.texture_size
    wavelengths = [412.5, 500.0, 587.3, 690.0]
    for k in (0, 7, 23):
        r, c = divmod(k, chart.cols)
        # The centre of the patch's middle texel.
        x = chart_scene.BORDER + c * (chart_scene.PATCH + chart_scene.BORDER) + 6.5
        y = chart_scene.BORDER + r * (chart_scene.PATCH + chart_scene.BORDER) + 6.5
        want = model.eval(chart.texels[k][None, :], wavelengths, encoding="srgb8")[0]
        for filt in ("nearest", "bilinear"):
            tex = texture(model_path, png, filter_type=filt)
            got = np.array(tex.eval(interaction(x / tw, y / th, wavelengths)))
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-6, err_msg=f"{filt}, patch {k}")


def test_the_model_gives_the_measured_chip_back_at_its_texel(model_path, chart_png):
    # The reason for the plugin: the texel of a chip uplifts into that chip's own family.
    chart, _ = chart_png
    model = uplift.Model.load(model_path)
    spectra = model.uplift(chart.texels, encoding="srgb8")
    lab_uplift = uplift.reflectance_lab(spectra, "F11")
    lab_measured = uplift.reflectance_lab(chart.spectra, "F11")
    de = np.asarray(uplift.delta_e2000(lab_uplift, lab_measured))
    assert de.max() < 1.0, de


def test_bilinear_blends_the_spectra_of_neighbouring_texels(model_path, chart_png):
    chart, png = chart_png
    tw, th = chart.texture_size
    tex = texture(model_path, png, filter_type="bilinear")
    wl = [450.0, 550.0, 600.0, 650.0]
    # Exactly between the last card texel and the first texel of patch 0 (row of its centre).
    y = (chart_scene.BORDER + 6.5) / th
    left = np.array(tex.eval(interaction((chart_scene.BORDER - 0.5) / tw, y, wl)))
    right = np.array(tex.eval(interaction((chart_scene.BORDER + 0.5) / tw, y, wl)))
    mid = np.array(tex.eval(interaction(chart_scene.BORDER / tw, y, wl)))
    np.testing.assert_allclose(mid, 0.5 * (left + right), atol=1e-6)
    assert np.abs(left - right).max() > 0.01  # a real edge, so the blend is tested


def test_mean_and_eval_1_follow_the_texture(model_path, chart_png):
    chart, png = chart_png
    tex = texture(model_path, png, filter_type="nearest")
    assert 0.05 < tex.mean() < 0.6
    tw, th = chart.texture_size
    # On the grey card: the luminance of linear 0.18.
    y = float(tex.eval_1(interaction(1.5 / tw, 1.5 / th, [500.0] * 4)))
    assert abs(y - chart_scene.CARD) < 0.01


def test_bad_properties_are_clear_errors(model_path, chart_png, tmp_path):
    _, png = chart_png
    with pytest.raises(Exception, match="filter_type"):
        texture(model_path, png, filter_type="cubic")
    with pytest.raises(Exception, match="model"):
        mi.load_dict({"type": "uplift_bitmap", "filename": png})
    with pytest.raises(Exception):
        texture(str(tmp_path / "missing.uplift"), png)


def test_chart_render_matches_measured_spectra_where_the_sigmoid_does_not(model_path, tmp_path):
    result = render_chart.run(
        model_path, width=96, spp=16, patches=24, lights=("D65", "F11"), texture_dir=str(tmp_path)
    )
    table = result["table"]
    print(table)
    # Under D65 both uplifts reproduce the chart (the texels were made under D65).
    assert table["D65"]["uplift"]["avg"] <= 1.0, table["D65"]
    assert table["D65"]["bitmap"]["avg"] <= 1.0, table["D65"]
    # Under F11 the constrained uplift stays with the measured chips; the sigmoid does not.
    assert table["F11"]["uplift"]["avg"] <= 0.5, table["F11"]
    assert table["F11"]["bitmap"]["avg"] >= 3.0 * table["F11"]["uplift"]["avg"], table["F11"]


def llvm_library() -> str | None:
    """The newest Debian libLLVM (≥ 16: Dr.Jit's kernels need it) for the vectorised variant."""
    import glob
    import re

    found = []
    for path in glob.glob("/usr/lib/*/libLLVM-*.so") + glob.glob("/usr/lib/*/libLLVM.so.*"):
        m = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path))
        if m and int(m.group(1)) >= 16:
            found.append((int(m.group(1)), path))
    return max(found)[1] if found else None


def test_vectorised_variant_lookups_are_the_models_values(model_path):
    import subprocess

    env = dict(os.environ)
    if "DRJIT_LIBLLVM_PATH" not in env:
        lib = llvm_library()
        if lib is None:
            pytest.skip("no libLLVM >= 16 here (Debian: apt-get install libllvm19)")
        env["DRJIT_LIBLLVM_PATH"] = lib
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "check_vectorised.py")
    r = subprocess.run(
        [sys.executable, script, model_path], env=env, capture_output=True, text=True
    )
    print(r.stdout, r.stderr[-2000:])
    if r.returncode == 3:
        pytest.skip(r.stdout.strip())
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    assert r.stdout.count("max |texture - model|") == 4


def test_the_committed_appearance_csv_is_the_one_the_spectra_give():
    import csv

    import render_appearance

    with open(render_appearance.APPEARANCE_CSV, newline="") as f:
        committed = list(csv.reader(f))
    chart = render_appearance.colorchecker_chart()
    assert committed == render_appearance.appearance_rows(chart)
    assert len(committed) == 25


def test_colorchecker_appearance_constraints_render_their_f11_targets(tmp_path):
    # 24 appearance constraints (the ColorChecker's texels, each with its measured F11 colour as
    # the target) fitted by the CLI; the chart rendered with uplift_bitmap under F11 shows the
    # targets, where Mitsuba's bitmap (the sigmoid table) shows the sigmoid's metamers.
    import subprocess

    import render_appearance

    try:
        cli = render_appearance.find_cli()
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.fail(f"cannot build the CLI: {e}")
    model_path, report, _ = render_appearance.fit_model(cli, str(tmp_path))
    met = report["report"]["appearance"]
    assert len(met) == 24, [c["name"] for c in met]
    for c in met:
        (t,) = c["targets"]
        assert t["illuminant"] == "F11" and not t["fell_back"], c
        assert t["delta_e2000"] < 1e-6, c
    # The Munsell atlas loses its chips outside sRGB; none of the chart's constraints may go.
    rejected = {r["name"] for r in report["report"]["rejected"]}
    assert not rejected & {c["name"] for c in met}, report["report"]["rejected"]
    result = render_appearance.run(
        model_path, width=96, spp=256, lights=("F11",), texture_dir=str(tmp_path)
    )
    f11 = result["table"]["F11"]
    print({m: (round(v["avg"], 3), round(v["max"], 3)) for m, v in f11.items()})
    # The frame: the measured chart's render against the targets is noise only.
    assert f11["measured"]["avg"] <= 0.5, f11["measured"]
    assert f11["uplift"]["avg"] <= 0.5, f11["uplift"]
    assert f11["uplift"]["avg"] < f11["bitmap"]["avg"], (f11["uplift"], f11["bitmap"])
