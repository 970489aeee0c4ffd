"""`uplift.Client` against a scripted stand-in service (a local `http.server`): which answers it
tries again, how long it waits, and what it raises once its tries are spent."""

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

import uplift

SPECTRUM = {"wavelengths": [380.0, 385.0], "spectra": [[0.25, 0.5]]}


class Scripted:
    """A service that gives the scripted answers `(status, headers)` in turn, then 200s."""

    def __init__(self, script):
        self.script = list(script)
        self.calls = 0
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                self.rfile.read(int(self.headers.get("Content-Length", 0)))
                outer.calls += 1
                if outer.script:
                    status, headers = outer.script.pop(0)
                    body = json.dumps({"status": status, "title": "busy"}).encode()
                    self.send_response(status)
                    self.send_header("Content-Type", "application/problem+json")
                    for k, v in headers.items():
                        self.send_header(k, v)
                else:
                    body = json.dumps(SPECTRUM).encode()
                    self.send_response(200)
                    self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def scripted():
    made = []

    def make(*script):
        s = Scripted(script)
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


def test_busy_answers_are_tried_again_with_their_retry_after(scripted):
    s = scripted((503, {"Retry-After": "0"}), (429, {"Retry-After": "0"}))
    client = uplift.Client(s.url, retries=2, backoff=5.0)
    start = time.monotonic()
    spectra = client.uplift([[0.2, 0.4, 0.6]])
    assert s.calls == 3
    assert spectra.shape == (1, 2) and spectra[0, 1] == 0.5
    # Retry-After 0 was honoured rather than the 5 s backoff.
    assert time.monotonic() - start < 4.0


def test_without_retry_after_the_backoff_doubles(scripted):
    s = scripted((503, {}), (503, {}))
    client = uplift.Client(s.url, retries=2, backoff=0.2)
    start = time.monotonic()
    client.uplift([[0.2, 0.4, 0.6]])
    assert s.calls == 3
    # Waits of 0.2 s and then 0.4 s.
    assert time.monotonic() - start >= 0.6


def test_spent_tries_raise_the_last_answer(scripted):
    s = scripted(*[(503, {"Retry-After": "0"})] * 3)
    with pytest.raises(uplift.ServiceError) as e:
        uplift.Client(s.url, retries=1).uplift([[0.2, 0.4, 0.6]])
    assert e.value.status == 503 and e.value.retry_after == 0.0
    assert s.calls == 2


def test_other_errors_are_not_tried_again(scripted):
    s = scripted((400, {}), (404, {}))
    with pytest.raises(uplift.ServiceError) as e:
        uplift.Client(s.url, retries=3).uplift([[0.2, 0.4, 0.6]])
    assert e.value.status == 400
    assert s.calls == 1


def test_a_refused_connection_is_tried_again_then_raised():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    # Nothing listens on `port` now.
    client = uplift.Client(f"http://127.0.0.1:{port}", retries=2, backoff=0.1)
    start = time.monotonic()
    with pytest.raises(OSError):
        client.uplift([[0.2, 0.4, 0.6]])
    assert time.monotonic() - start >= 0.3  # waited 0.1 s and then 0.2 s


@pytest.mark.parametrize("retries", [-1, 1.5, True, "2"])
def test_bad_retry_counts_are_refused(retries):
    with pytest.raises(ValueError, match="retries"):
        uplift.Client("http://127.0.0.1:1", retries=retries)
