"""Tests of the Python package against the CLI's answers: shapes, dtypes, bad input.

The model is a small Munsell fit (base depth 3) written once per session; the CLI (`uplift`,
built from this repository by cargo) answers the same queries for comparison. The CLI tests are
skipped only when the binary cannot be built.
"""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import uplift

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "munsell3.uplift"
    uplift.fit(atlas="munsell", depth=3).save(path)
    return path


@pytest.fixture(scope="session")
def model(model_path):
    return uplift.Model.load(model_path)


@pytest.fixture(scope="session")
def cli():
    """The `uplift` binary of this repository, brought up to date by cargo (or $UPLIFT_CLI)."""
    exe = os.environ.get("UPLIFT_CLI")
    if exe:
        return exe
    try:
        subprocess.run(["cargo", "build", "-q", "-p", "uplift-cli"], cwd=ROOT, check=True)
    except (OSError, subprocess.CalledProcessError) as e:
        if os.environ.get("UPLIFT_CI"):  # in CI a missing binary is a failure, not a skip
            raise
        pytest.skip(f"cannot build the CLI: {e}")
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "debug" / "uplift")


def cli_query(cli, model_path, lines, encoding):
    out = subprocess.run(
        [cli, "query", "--model", str(model_path), "--encoding", encoding],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
    )
    return out


def cli_spectra(cli, model_path, rgb, encoding):
    out = cli_query(cli, model_path, [" ".join(repr(float(v)) for v in c) for c in rgb], encoding)
    assert out.returncode == 0, out.stderr
    values = [[float(x) for x in r.split(",")] for r in out.stdout.splitlines() if r]
    return np.array(values, dtype=np.float32)


def test_uplift_matches_the_cli(model, model_path, cli):
    rng = np.random.default_rng(1)
    rgb = rng.random((20, 3))
    for encoding in ["srgb", "linear"]:
        ours = model.uplift(rgb, encoding=encoding)
        theirs = cli_spectra(cli, model_path, rgb, encoding)
        assert theirs.shape == ours.shape, (theirs.shape, ours.shape)
        np.testing.assert_array_equal(ours, theirs)


def test_uint8_matches_the_cli_srgb8(model, model_path, cli):
    rng = np.random.default_rng(2)
    texels = rng.integers(0, 256, (15, 3), dtype=np.uint8)
    ours = model.uplift(texels)
    lines = [" ".join(str(int(v)) for v in t) for t in texels]
    out = cli_query(cli, model_path, lines, "srgb8")
    assert out.returncode == 0, out.stderr
    theirs = np.array([[float(x) for x in r.split(",")] for r in out.stdout.splitlines() if r])
    np.testing.assert_array_equal(ours, theirs.astype(np.float32))


def test_snapped_texels_match_the_cli(model, model_path, cli):
    # Texels at constraints' rounded RGB snap into their families, in both.
    lin = model.constraint_rgb[:40]
    enc = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    texels = np.round(enc * 255).astype(np.uint8)
    ours = model.uplift(texels)
    out = cli_query(cli, model_path, [" ".join(str(int(v)) for v in t) for t in texels], "srgb8")
    assert out.returncode == 0, out.stderr
    theirs = np.array([[float(x) for x in r.split(",")] for r in out.stdout.splitlines() if r])
    np.testing.assert_array_equal(ours, theirs.astype(np.float32))
    # Snapping changes the answer: the texel's plain sRGB uplift differs for some of them.
    plain = model.uplift(texels.astype(np.float64) / 255.0, encoding="srgb")
    assert np.abs(plain - ours).max() > 1e-4


def test_error_messages_are_the_clis(model, model_path, cli):
    out = cli_query(cli, model_path, ["0.2 1.5 0.3"], "linear")
    assert out.returncode != 0
    with pytest.raises(ValueError) as e:
        model.uplift(np.array([[0.2, 1.5, 0.3]]), encoding="linear")
    assert str(e.value) == "rgb[0]: g = 1.5 lies outside [0, 1]"
    assert "line 1: g = 1.5 lies outside [0, 1]" in out.stderr
    out = cli_query(cli, model_path, ["0.2 nan 0.3"], "srgb")
    assert "line 1: NaN is not a colour" in out.stderr
    with pytest.raises(ValueError, match=r"^rgb\[0\]: NaN is not a colour$"):
        model.uplift(np.array([[0.2, np.nan, 0.3]]))
    out = cli_query(cli, model_path, ["1 2.5 3"], "srgb8")
    assert "line 1: srgb8 values must be integers 0–255" in out.stderr
    with pytest.raises(ValueError, match="srgb8 values must be integers 0–255"):
        model.uplift(np.array([[1.0, 2.5, 3.0]]), encoding="srgb8")


def test_shapes_and_dtypes(model):
    assert model.wavelengths.shape == (81,)
    assert model.wavelengths[0] == 380.0 and model.wavelengths[-1] == 780.0
    for shape in [(3,), (5, 3), (2, 4, 3), (1, 1, 1, 3), (0, 3)]:
        out = model.uplift(np.full(shape, 0.5))
        assert out.shape == shape[:-1] + (81,)
        assert out.dtype == np.float32
    out = model.uplift(np.full((2, 3, 3), 128, np.uint8))
    assert out.shape == (2, 3, 81) and out.dtype == np.float32
    assert model.uplift(np.full((4, 3), 0.5, np.float32)).dtype == np.float32
    assert model.uplift([0.1, 0.2, 0.3]).shape == (81,)


def test_eval_interpolates_the_grid(model):
    rgb = np.random.default_rng(3).random((7, 2, 3))
    grid = model.uplift(rgb)
    lam = [380.0, 402.5, 550.0, 780.0]
    at = model.eval(rgb, lam)
    assert at.shape == (7, 2, 4) and at.dtype == np.float32
    want = np.stack([np.interp(lam, model.wavelengths, g) for g in grid.reshape(-1, 81)])
    np.testing.assert_allclose(at.reshape(-1, 4), want, atol=2e-6)
    assert model.eval(rgb, []).shape == (7, 2, 0)


def test_round_trip_is_the_colour(model):
    # Under D65 a spectrum's linear RGB is the query's: the 81 samples are not zeros or noise.
    out = model.uplift(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), encoding="linear")
    assert np.all(out[0] == 0.0) and np.allclose(out[1], 1.0, atol=1e-4)


def test_bad_input(model):
    with pytest.raises(ValueError, match=r"rgb\[1\]: NaN is not a colour"):
        model.uplift(np.array([[0.1, 0.2, 0.3], [np.nan, 0.2, 0.3]]))
    with pytest.raises(ValueError, match=r"rgb\[0, 1\]: b = -0.5 lies outside \[0, 1\]"):
        model.uplift(np.array([[[0.1, 0.2, 0.3], [0.1, 0.2, -0.5]]]))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        model.uplift(np.zeros((4, 4)))
    with pytest.raises(ValueError, match=r"shape"):
        model.uplift(np.zeros(()))
    with pytest.raises(ValueError, match="encoding"):
        model.uplift(np.zeros((1, 3)), encoding="gamma")
    with pytest.raises(ValueError, match=r"r = 300 lies outside \[0, 255\]"):
        model.uplift(np.array([[300.0, 2.0, 3.0]]), encoding="srgb8")
    with pytest.raises(ValueError, match=r"rgb\[2\]: g = 1.5"):
        model.uplift(np.array([[0.1] * 3, [0.2] * 3, [0.3, 1.5, 2.0]]))
    with pytest.raises(ValueError, match="wavelengths"):
        model.eval(np.zeros((1, 3)), [500.0, float("nan")])
    with pytest.raises(ValueError, match="g = inf lies outside"):
        model.uplift(np.array([[0.1, np.inf, 0.3]]))


def test_non_contiguous_arrays_read_in_logical_order(model):
    rng = np.random.default_rng(4)
    big = rng.random((6, 8, 3))
    view = big[::2, ::-3]
    assert not view.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(model.uplift(view), model.uplift(np.ascontiguousarray(view)))
    t = rng.integers(0, 256, (5, 3, 4), dtype=np.uint8)[:, :, 1:]
    assert not t.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(model.uplift(t), model.uplift(np.ascontiguousarray(t)))
    fortran = np.asfortranarray(rng.random((4, 5, 3)))
    np.testing.assert_array_equal(model.uplift(fortran), model.uplift(np.ascontiguousarray(fortran)))


def test_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        uplift.Model.load(tmp_path / "missing.uplift")
    bad = tmp_path / "bad.uplift"
    bad.write_bytes(b"P6 not a model at all")
    with pytest.raises(OSError, match="not an uplift model"):
        uplift.Model.load(bad)
    with pytest.raises(OSError):
        uplift.fit(constraints=[tmp_path / "missing.csv"])
    with pytest.raises(ValueError, match="gamut"):
        uplift.fit(gamut="cmyk")


def test_info_is_the_inspect_summary(model):
    info = model.info()
    assert isinstance(info, dict)
    assert info["constraints"] == len(model.constraint_names) > 1000
    assert info["gamut"] in ("srgb", "Srgb", "sRGB")
    assert info["base_cells"] == 8


def test_fit_from_a_constraint_file(tmp_path):
    lam = list(range(380, 781, 5))
    rows = ["name," + ",".join(str(l) for l in lam)]
    rows.append("flat," + ",".join("0.4" for _ in lam))
    rows.append("ramp," + ",".join(f"{0.1 + 0.8 * i / 80:.4f}" for i in range(81)))
    path = tmp_path / "two.csv"
    path.write_text("\n".join(rows) + "\n")
    m = uplift.fit(constraints=[path], depth=2)
    assert m.constraint_names == ["flat", "ramp"]
    assert "2 constraints" in repr(m)


def test_a_direct_field_answers_as_its_file_does(tmp_path):
    m = uplift.fit(atlas="tcs", depth=3, field="direct")
    assert m.info()["config"]["field"] == "direct"
    path = tmp_path / "d.uplift"
    size = m.save(path)
    back = uplift.Model.load(path)
    rgb = np.random.default_rng(9).random((50, 3))
    np.testing.assert_array_equal(m.uplift(rgb, encoding="linear"), back.uplift(rgb, encoding="linear"))
    # With what loading builds: a bigger file, read back to the same answers.
    assert m.save(tmp_path / "c.uplift", with_cache=True) > size
    cached = uplift.Model.load(tmp_path / "c.uplift")
    np.testing.assert_array_equal(m.uplift(rgb, encoding="linear"), cached.uplift(rgb, encoding="linear"))
    at = m.constraint_rgb
    spectra = m.uplift(at, encoding="linear")
    assert np.all((spectra >= 0) & (spectra <= 1))
    with pytest.raises(ValueError, match="auto, cached or direct"):
        uplift.fit(atlas="tcs", field="sparse")


def test_out_is_filled_in_place(model):
    rgb = np.random.default_rng(5).random((3, 4, 3))
    out = np.full((3, 4, 81), -1.0, np.float32)
    back = model.uplift(rgb, out=out)
    assert back is out
    np.testing.assert_array_equal(out, model.uplift(rgb))
    with pytest.raises(ValueError, match="shape"):
        model.uplift(rgb, out=np.zeros((3, 81), np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        model.uplift(rgb, out=np.zeros((4, 3, 81), np.float32).transpose(1, 0, 2))
    with pytest.raises(TypeError):
        model.uplift(rgb, out=np.zeros((3, 4, 81), np.float64))


def test_large_textures_take_the_distinct_colour_path_with_the_same_answers(model):
    # 2048 x 2048 texels (the size from which colours are deduplicated) of 64 colours: each
    # uplifted once, into its first texel's row, then copied; row by row the same answers.
    rng = np.random.default_rng(6)
    palette = rng.integers(0, 256, (64, 3), dtype=np.uint8)
    tex = palette[rng.integers(0, 64, (2048, 2048))]
    out = model.uplift(tex)
    np.testing.assert_array_equal(out[17, 5], model.uplift(tex[17, 5]))
    np.testing.assert_array_equal(out.reshape(-1, 81)[::997], model.uplift(tex.reshape(-1, 3)[::997]))


def test_fetch_then_eval_is_eval(model):
    rng = np.random.default_rng(5)
    texels = rng.integers(0, 256, (50, 3), dtype=np.uint8)
    fetched = model.fetch(texels, encoding="srgb8")
    assert len(fetched) == 50
    lam = [380.0, 451.3, 555.0, 779.0]
    np.testing.assert_array_equal(fetched.eval(lam), model.eval(texels, lam, encoding="srgb8"))
    # One row of wavelengths per evaluated row, through an index, from a transposed view.
    index = rng.integers(0, 50, 200)
    per_row = rng.uniform(360.0, 830.0, (4, 200)).astype(np.float32).T
    assert not per_row.flags["C_CONTIGUOUS"]
    got = fetched.eval(per_row, index=index)
    grid = model.uplift(texels, encoding="srgb8")
    want = np.stack([np.interp(per_row[j], model.wavelengths, grid[i]) for j, i in enumerate(index)])
    np.testing.assert_allclose(got, want, atol=2e-6)
    blended = fetched.blend([3, 7], [0.25, 0.75], lam)
    np.testing.assert_allclose(blended, 0.25 * fetched.eval(lam)[3] + 0.75 * fetched.eval(lam)[7], atol=1e-6)


def test_fetch_and_eval_refuse_bad_input(model):
    fetched = model.fetch(np.array([[0.1, 0.2, 0.3], [0.5, 0.5, 0.5]]))
    with pytest.raises(ValueError, match=r"rgb\[1\]: NaN is not a colour"):
        model.fetch(np.array([[0.1, 0.2, 0.3], [np.nan, 0.2, 0.3]]))
    with pytest.raises(ValueError, match=r"index\[1\] = 2 lies outside 0..2"):
        fetched.eval([500.0], index=np.array([0, 2]))
    with pytest.raises(ValueError, match="rows"):
        fetched.eval(np.full((3, 4), 500.0), index=np.array([0, 1]))
    with pytest.raises(ValueError, match="not a finite number"):
        fetched.eval([500.0, np.inf])
    with pytest.raises(ValueError, match="row 5 lies outside"):
        fetched.blend([5], [1.0], [500.0])
    with pytest.raises(ValueError, match="weights"):
        fetched.blend([0, 1], [1.0], [500.0])


def test_colour_data_and_colorimetry():
    assert "F11" in uplift.illuminant_names() and "LED-B3" in uplift.illuminant_names()
    d65 = uplift.illuminant("D65")
    # CIE 15 table values: 109.354 at 500 nm, 100 at 560 nm (the normalisation).
    assert d65.shape == (81,) and abs(d65[24] - 109.354) < 1e-3 and abs(d65[36] - 100.0) < 1e-9
    with pytest.raises(ValueError, match="unknown illuminant"):
        uplift.illuminant("D66")
    atlas = uplift.atlas("munsell")
    assert len(atlas["names"]) == atlas["spectra"].shape[0] == 1269
    # The perfect white is white in every light; sRGB white is (1, 1, 1) under D65.
    white = np.ones((1, 81))
    np.testing.assert_allclose(uplift.reflectance_lab(white, "F11"), [[100.0, 0.0, 0.0]], atol=1e-9)
    np.testing.assert_allclose(uplift.reflectance_rgb(white), [[1.0, 1.0, 1.0]], atol=1e-9)
    # The D65 white (CIE 15: 0.95047, 1, 1.08883) is RGB white; the sRGB red primary's XYZ
    # (IEC 61966-2-1: 0.4124, 0.2126, 0.0193) is red.
    np.testing.assert_allclose(uplift.xyz_to_rgb([0.95047, 1.0, 1.08883]), [1.0, 1.0, 1.0], atol=2e-3)
    np.testing.assert_allclose(uplift.xyz_to_rgb([[0.4124, 0.2126, 0.0193]]), [[1.0, 0.0, 0.0]], atol=2e-3)
    np.testing.assert_array_equal(uplift.to_srgb8(np.array([[0.0, 0.2158605, 1.0]])), [[0, 128, 255]])
    # Sharma, Wu and Dalal (2005), table 1, pairs 1 and 7.
    lab1 = np.array([[50.0, 2.6772, -79.7751], [50.0, 0.0, 0.0]])
    lab2 = np.array([[50.0, 0.0, -82.7485], [50.0, -1.0, 2.0]])
    np.testing.assert_allclose(uplift.delta_e2000(lab1, lab2), [2.0425, 2.3669], atol=1e-4)
    np.testing.assert_allclose(uplift.xyz_to_lab([0.5, 0.5, 0.5], [1.0, 1.0, 1.0])[0], 76.0693, atol=1e-4)
    with pytest.raises(ValueError, match="white"):
        uplift.xyz_to_lab([[0.5, 0.5, 0.5]], [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="differ in shape"):
        uplift.delta_e2000(lab1, lab2[:1])
