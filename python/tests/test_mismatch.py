"""Mismatch regions and appearance constraints against an independent solver: scipy's HiGHS for
the support of the region in every direction, and SLSQP on CIELAB for the nearest reachable
colour of targets beyond it. The colour weights come from the package (linear, so exact as
matrices); the optimisation is scipy's, not the package's Clarabel."""

import concurrent.futures
import os

import numpy as np
import pytest

import uplift

if os.environ.get("UPLIFT_CI"):
    import scipy.optimize as opt  # in CI a missing scipy is a failure
else:
    opt = pytest.importorskip("scipy.optimize")

LIGHTS = ["FL11", "LED-B3", "A"]
EYE = np.eye(uplift.SAMPLES)
A = uplift.reflectance_rgb(EYE).T  # (3, 81): RGB under the model's white


def weights(light):
    return uplift.reflectance_xyz(EYE, light).T  # (3, 81): XYZ under `light`, white Y = 1


def smooth_reflectances(n, seed):
    """Reflectances with a few broad bumps on a floor, in (0, 1)."""
    rng = np.random.default_rng(seed)
    i = np.arange(uplift.SAMPLES)
    out = []
    while len(out) < n:
        r = np.full(uplift.SAMPLES, rng.uniform(0.05, 0.3))
        for _ in range(rng.integers(1, 4)):
            r += rng.uniform(0.1, 0.5) * np.exp(-(((i - rng.uniform(0, 80)) / rng.uniform(6, 25)) ** 2))
        r = np.minimum(r, 0.95)
        if np.all((A @ r > 0.005) & (A @ r < 0.995)):
            out.append(r)
    return out


@pytest.fixture(scope="module")
def model():
    return uplift.fit(atlas="tcs", depth=2)


def supports(job):
    """max dᵀ B r subject to A r = rgb, 0 <= r <= 1, by HiGHS, for each direction d of `job`."""
    import scipy.optimize as opt

    b, rgb, directions = job
    out = []
    for d in directions:
        res = opt.linprog(-(d @ b), A_eq=A, b_eq=rgb, bounds=(0, 1), method="highs")
        assert res.status == 0, res.message
        out.append(-res.fun)
    return out


def test_support_agrees_with_highs_in_every_direction(model):
    regions, jobs = [], []
    for k, r in enumerate(smooth_reflectances(100, seed=5)):
        rgb = A @ r
        for light in LIGHTS:
            b = weights(light)
            region = model.mismatch(list(rgb), light, encoding="linear", directions=200)
            assert len(region["boundary"]) == 200
            directions = [np.array(p["direction"]) for p in region["boundary"]]
            regions.append((k, light, rgb, region))
            jobs.append((b, rgb, directions))
    # 60,000 linear programs: on every core.
    with concurrent.futures.ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        theirs_all = list(pool.map(supports, jobs, chunksize=4))
    worst = 0.0
    for (k, light, rgb, region), theirs in zip(regions, theirs_all):
        for p, h in zip(region["boundary"], theirs):
            ours = np.array(p["direction"]) @ np.array(p["xyz"])
            worst = max(worst, abs(ours - h))
            assert abs(ours - h) < 1e-3, (k, light, ours, h)
            refl = np.array(p["reflectance"])
            assert refl.min() >= 0 and refl.max() <= 1
            assert np.abs(A @ refl - rgb).max() < 1e-4
    print(f"largest support difference against HiGHS over {len(regions)} regions: {worst:.2e}")


def lab_of(xyz, white):
    """CIELAB of XYZ relative to `white`, as CIE 15 states it."""
    t = xyz / white
    d = 6 / 29
    f = np.where(t > d**3, np.cbrt(t), t / (3 * d * d) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def nearest_by_slsqp(rgb, b, target, start):
    """The reflectance minimising |Lab(B r) - target|² with A r = rgb, 0 <= r <= 1."""
    white = b.sum(axis=1)
    res = opt.minimize(
        lambda r: np.sum((lab_of(b @ r, white) - target) ** 2),
        start,
        method="SLSQP",
        bounds=[(0, 1)] * uplift.SAMPLES,
        constraints=[{"type": "eq", "fun": lambda r: A @ r - rgb}],
        options={"maxiter": 500, "ftol": 1e-12},
    )
    return lab_of(b @ res.x, white)


def test_targets_beyond_the_region_are_refused_with_the_nearest_colour(model):
    b = weights("FL11")
    worst = 0.0
    for k, r in enumerate(smooth_reflectances(20, seed=9)):
        rgb = A @ r
        region = model.mismatch(list(rgb), "FL11", encoding="linear", directions=64)
        # Beyond the boundary point in some direction, by 3 to 10 units of CIELAB.
        p = region["boundary"][(7 * k) % 64]
        lab = np.array([p["lab"]["l"], p["lab"]["a"], p["lab"]["b"]])
        centre = lab_of(np.array(region["answer"]["xyz"]), b.sum(axis=1))
        out = lab + (3 + k % 8) * (lab - centre) / np.linalg.norm(lab - centre)
        out[0] = np.clip(out[0], 0, 100)
        target = ("FL11", tuple(out))
        with pytest.raises(ValueError, match="nearest reachable"):
            uplift.solve_appearance(list(rgb), [target])
        got = uplift.solve_appearance(list(rgb), [target], fallback="nearest")["targets"][0]
        assert got["fell_back"]
        reached = np.array([got["reached"][c] for c in "lab"])
        theirs = nearest_by_slsqp(rgb, b, out, np.array(p["reflectance"]))
        de = uplift.delta_e2000(reached, theirs)
        worst = max(worst, float(de))
        assert de < 0.05, (k, reached, theirs)
    print(f"largest nearest-colour difference against SLSQP: ΔE2000 {worst:.3f}")


def test_feasible_targets_are_met_and_bad_input_refused():
    for r in smooth_reflectances(10, seed=2):
        rgb = A @ r
        targets = [(l, tuple(uplift.reflectance_lab(r, l))) for l in LIGHTS]
        got = uplift.solve_appearance(list(rgb), targets)
        refl = np.array(got["reflectance"])
        assert uplift.delta_e2000(
            uplift.reflectance_lab(refl, "D65"), uplift.reflectance_lab(r, "D65")
        ) < 1e-3
        assert all(t["delta_e2000"] < 0.05 for t in got["targets"])
    with pytest.raises(ValueError, match="F99"):
        uplift.solve_appearance([0.2, 0.2, 0.2], [("F99", (50, 0, 0))])
    with pytest.raises(ValueError, match="L\\*"):
        uplift.solve_appearance([0.2, 0.2, 0.2], [("F11", (150, 0, 0))])


def test_fit_takes_appearance_files(tmp_path, model):
    f = tmp_path / "a.csv"
    f.write_text("name,r,g,b,illuminant,L,a,b\nsofa,0.2,0.2,0.2,F11,51.84,2,-2\n")
    m = uplift.fit(atlas="tcs", depth=2, appearance=[f])
    spectrum = m.uplift(np.array([0.2, 0.2, 0.2]), encoding="linear")
    lab = uplift.reflectance_lab(spectrum.astype(np.float64), "F11")
    assert uplift.delta_e2000(lab, np.array([51.84, 2, -2])) < 0.05
    f.write_text("name,r,g,b,illuminant,L,a,b\nsofa,0.3,0.05,0.03,F11,60,-110,40\n")
    with pytest.raises(ValueError, match="nearest reachable"):
        uplift.fit(atlas="tcs", depth=2, appearance=[f])
    with pytest.raises(ValueError, match="mismatch region|directions"):
        model.mismatch([0.2, 0.4, 0.6], "F11", directions=2)
