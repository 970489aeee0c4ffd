"""`uplift.Client` against the real `uplift-server` of this repository (built by cargo, or
$UPLIFT_SERVER), serving the test model: the answers are the local model's."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import uplift

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    exe = os.environ.get("UPLIFT_SERVER")
    if not exe:
        try:
            subprocess.run(["cargo", "build", "-q", "-p", "uplift-server"], cwd=ROOT, check=True)
        except (OSError, subprocess.CalledProcessError) as e:
            if os.environ.get("UPLIFT_CI"):  # in CI a missing binary is a failure, not a skip
                raise
            pytest.skip(f"cannot build the server: {e}")
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        exe = str(target / "debug" / "uplift-server")
    path = tmp_path_factory.mktemp("served") / "tcs.uplift"
    model = uplift.fit(atlas="tcs", depth=3)
    model.save(path)
    env = dict(os.environ, UPLIFT_TOKEN="s3cret", UPLIFT_CACHE_DIR=str(path.parent))
    proc = subprocess.Popen(
        [exe, "--model", str(path), "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env=env,
        text=True,
    )
    line = proc.stdout.readline().strip()
    if not line.startswith("listening on "):
        proc.kill()
        pytest.fail(f"server did not start: {line!r}")
    url = "http://" + line.removeprefix("listening on ")
    uplift.Client(url, token="s3cret").wait_ready(60)
    yield url, model
    proc.kill()
    proc.wait()


def test_uplift_is_the_local_models(service):
    url, model = service
    client = uplift.Client(url, token="s3cret")
    assert client.health()["status"] == "ok"
    assert client.wait_ready(1)["models"] == ["tcs"]
    ids = [m["id"] for m in client.models()]
    assert ids == ["tcs"]
    rgb = np.random.default_rng(7).random((2, 3, 3))
    got = client.uplift(rgb, model="tcs", encoding="linear")
    assert got.shape == (2, 3, 81) and got.dtype == np.float32
    np.testing.assert_allclose(got, model.uplift(rgb, encoding="linear"), atol=1e-6)
    texels = np.array([[12, 200, 99], [255, 255, 255]], dtype=np.uint8)
    np.testing.assert_allclose(client.uplift(texels), model.uplift(texels), atol=1e-6)
    some = client.uplift([[0.5, 0.5, 0.5]], wavelengths=(400, 700, 100), full=True)
    assert some["wavelengths"] == [400.0, 500.0, 600.0, 700.0]


def test_errors_carry_the_problem(service):
    url, _ = service
    with pytest.raises(uplift.ServiceError) as e:
        uplift.Client(url).models()
    assert e.value.status == 401
    client = uplift.Client(url, token="s3cret")
    with pytest.raises(uplift.ServiceError) as e:
        client.uplift([[0.1, 0.2, 1.5]])
    assert e.value.status == 422 and "1.5" in str(e.value)
    with pytest.raises(uplift.ServiceError) as e:
        client.uplift([[0.1, 0.2, 0.3]], model="nope")
    assert e.value.status == 404
    with pytest.raises(ValueError, match="shape"):
        client.uplift([0.1, 0.2])
    with pytest.raises(ValueError, match="http"):
        uplift.Client("localhost:8080")
