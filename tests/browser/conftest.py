"""Fixtures of the browser tests: a small model, `uplift-server` started on it (with the job API,
and a second one behind a bearer token), and headless Debian Chromium driven through its
chromedriver (never one Selenium Manager would download).

The binaries are the checkout's debug builds (`cargo build -p uplift-server -p uplift-cli`);
UPLIFT_BIN_DIR points elsewhere. With UPLIFT_SCREENSHOTS=DIR the tests write their screenshots of
each view there (`docs/` for the README; CI leaves it unset so the tree stays clean).
"""

import base64
import json
import os
import pathlib
import subprocess
import time
import urllib.error
import urllib.request

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(os.environ.get("UPLIFT_BIN_DIR", ROOT / "target" / "debug"))
TOKEN = "page-test-token"


class Server:
    """A running `uplift-server` on 127.0.0.1:0."""

    def __init__(self, model, tmp, extra=(), env=None):
        self.out = open(tmp / "out", "w+")
        self.err = open(tmp / "err", "w+")
        self.proc = subprocess.Popen(
            [str(BIN / "uplift-server"), "--model", str(model), "--listen", "127.0.0.1:0", *extra],
            stdout=self.out, stderr=self.err, env={**os.environ, **(env or {})})
        addr = None
        for _ in range(200):
            self.out.seek(0)
            for line in self.out.read().splitlines():
                if line.startswith("listening on "):
                    addr = line.split()[-1]
            if addr or self.proc.poll() is not None:
                break
            time.sleep(0.05)
        if not addr:
            self.err.seek(0)
            raise RuntimeError(f"uplift-server did not start: {self.err.read()}")
        self.url = f"http://{addr}"
        for _ in range(200):
            try:
                urllib.request.urlopen(self.url + "/readyz", timeout=2)
                break
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.05)

    def get_json(self, path, token=None):
        req = urllib.request.Request(self.url + path, headers={"Accept": "application/json"})
        if token:
            req.add_header("Authorization", f"Bearer {token}")
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.load(r)

    def stop(self):
        self.proc.terminate()
        self.proc.wait(10)


@pytest.fixture(scope="session")
def model(tmp_path_factory):
    """A depth-3 model with the TCS atlas's 13 constraints (fits in a fraction of a second)."""
    path = tmp_path_factory.mktemp("model") / "tcs.uplift"
    subprocess.run([str(BIN / "uplift"), "fit", "--depth", "3", "--atlas", "tcs", "--out", str(path), "--quiet"],
                   check=True)
    return path


@pytest.fixture(scope="session")
def wide_model(tmp_path_factory):
    """A second model, on the Display P3 primaries with no constraints."""
    path = tmp_path_factory.mktemp("model") / "p3.uplift"
    subprocess.run([str(BIN / "uplift"), "fit", "--depth", "3", "--gamut", "p3", "--out", str(path), "--quiet"],
                   check=True)
    return path


@pytest.fixture(scope="session")
def server(model, wide_model, tmp_path_factory):
    """The two models (`tcs` the default), with the job API."""
    tmp = tmp_path_factory.mktemp("server")
    s = Server(model, tmp, ["--model", str(wide_model), "--jobs", "--data-dir", str(tmp / "jobs")])
    yield s
    s.stop()


@pytest.fixture(scope="session")
def token_server(model, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("token-server")
    s = Server(model, tmp, env={"UPLIFT_TOKEN": TOKEN})
    yield s
    s.stop()


def new_driver():
    """Headless Debian Chromium at 1280×800, its console log readable."""
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for arg in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,800",
                "--disable-gpu", "--force-device-scale-factor=1"]:
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(executable_path="/usr/bin/chromedriver"), options=options)


@pytest.fixture(scope="session")
def driver():
    d = new_driver()
    yield d
    d.quit()


@pytest.fixture()
def fresh_driver():
    """A browser of its own (its own sessionStorage)."""
    d = new_driver()
    yield d
    d.quit()


def shoot(driver, path):
    """A screenshot of the whole page (beyond the 1280×800 window) as PNG at `path`."""
    driver.execute_script("document.activeElement && document.activeElement.blur()")
    shot = driver.execute_cdp_cmd("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True})
    pathlib.Path(path).write_bytes(base64.b64decode(shot["data"]))


@pytest.fixture(scope="session")
def screenshots():
    """Where to write screenshots (UPLIFT_SCREENSHOTS), or None."""
    d = os.environ.get("UPLIFT_SCREENSHOTS")
    if not d:
        return None
    p = pathlib.Path(d)
    p.mkdir(parents=True, exist_ok=True)
    return p
