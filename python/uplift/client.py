"""`uplift.Client`: the uplift service (`uplift-server`) from Python, standard library only.

>>> client = uplift.Client("http://uplift.farm:8080", token=os.environ.get("UPLIFT_TOKEN"))
>>> [m["id"] for m in client.models()]
>>> spectra = client.uplift([[0.2, 0.4, 0.6]], encoding="linear")   # (1, 81) float32

Errors: `ServiceError` (the service's problem document: status, title, detail) for answers that
are not 2xx, `OSError` (`urllib.error.URLError`) when the service cannot be reached.

Every call the client makes is safe to repeat (reads, and uplifts, which are pure), so a call
that meets a busy service (429 or 503, whose `Retry-After` it honours, up to 30 s) or a refused
or dropped connection is tried again, `retries` times (default 4), waiting `backoff` seconds
(default 0.2) doubled each time, up to 10 s, when the service names no delay. Other errors are
raised at once. This is the policy of the Rust client too, stated once in the `uplift-api` crate
(`api/src/retry.rs`, `RetryPolicy`); the constants below repeat its numbers, and
`tests/tests/retry_policy.rs` fails if they differ.
"""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

__all__ = ["Client", "ServiceError"]

#: Answers that mean "busy, ask again": too many requests, service unavailable.
RETRY_STATUSES = (429, 503)
#: Tries after the first (`RetryPolicy::retries`).
RETRIES = 4
#: Seconds before the second try when the service names no delay, doubled for every later one.
BACKOFF = 0.2
#: The longest wait computed from the backoff, seconds.
MAX_BACKOFF = 10.0
#: The longest wait honoured from `Retry-After`, seconds.
MAX_RETRY_AFTER = 30.0


def _seconds(retry_after: Optional[str]) -> Optional[float]:
    """A `Retry-After` in seconds (the delay form); None when absent, a date or negative."""
    try:
        s = float(retry_after or "")
    except ValueError:
        return None
    return s if s >= 0 else None


def _retryable(e: Exception) -> bool:
    """Whether `e` is worth trying again: a busy service, or a refused, reset or dropped
    connection (not a bad address, a TLS failure or any other answer)."""
    if isinstance(e, ServiceError):
        return e.status in RETRY_STATUSES
    if isinstance(e, urllib.error.URLError):
        return isinstance(e.reason, ConnectionError)
    return isinstance(e, ConnectionError)


class ServiceError(RuntimeError):
    """An answer that is not 2xx, with the service's problem document (RFC 9457)."""

    def __init__(
        self, status: int, problem: Dict[str, Any], retry_after: Optional[float] = None
    ):
        self.status = status
        self.problem = problem
        #: The answer's `Retry-After` in seconds, when it gave one.
        self.retry_after = retry_after
        title = problem.get("title", "error")
        detail = problem.get("detail")
        super().__init__(f"{status} {title}" + (f": {detail}" if detail else ""))


class Client:
    """A client of one uplift service at `url`, with an optional Bearer `token`."""

    def __init__(
        self,
        url: str,
        token: Optional[str] = None,
        timeout: float = 30.0,
        retries: int = RETRIES,
        backoff: float = BACKOFF,
    ):
        if not url.startswith(("http://", "https://")):
            raise ValueError(f"url {url!r} must start with http:// or https://")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be a whole number >= 0, not {retries!r}")
        if not backoff >= 0:
            raise ValueError(f"backoff must be >= 0 seconds, not {backoff!r}")
        self.url = url.rstrip("/")
        self.token = token or None
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff

    def _request(
        self, method: str, path: str, body: Optional[dict] = None, retry: bool = True
    ) -> Any:
        """One call, tried again on a busy service or a lost connection (see the module)."""
        attempt = 0
        while True:
            try:
                return self._request_once(method, path, body)
            except (ServiceError, urllib.error.URLError, ConnectionError) as e:
                if not retry or attempt >= self.retries or not _retryable(e):
                    raise
                named = e.retry_after if isinstance(e, ServiceError) else None
                if named is None:
                    delay = min(self.backoff * 2**attempt, MAX_BACKOFF)
                else:
                    delay = min(named, MAX_RETRY_AFTER)
            time.sleep(delay)
            attempt += 1

    def _request_once(self, method: str, path: str, body: Optional[dict]) -> Any:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method)
        req.add_header("Accept", "application/json")
        if data is not None:
            req.add_header("Content-Type", "application/json")
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                return json.loads(r.read() or b"null")
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                problem = json.loads(raw)
            except ValueError:
                problem = {"title": e.reason, "detail": raw.decode(errors="replace")[:500]}
            raise ServiceError(
                e.code,
                problem if isinstance(problem, dict) else {},
                _seconds(e.headers.get("Retry-After")),
            ) from None

    def health(self) -> Dict[str, Any]:
        """`GET /healthz`."""
        return self._request("GET", "/healthz")

    def wait_ready(self, timeout: float = 60.0) -> Dict[str, Any]:
        """Polls `GET /readyz` until the service has loaded its models (it answers 503 while
        they load); `TimeoutError` after `timeout` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return self._request("GET", "/readyz", retry=False)
            except ServiceError as e:
                if e.status != 503 or time.monotonic() > deadline:
                    if e.status == 503:
                        raise TimeoutError(f"{self.url} not ready after {timeout} s: {e}") from e
                    raise
            time.sleep(0.1)

    def models(self) -> List[Dict[str, Any]]:
        """The served models (`GET /v1/models`), each as the service describes it."""
        return self._request("GET", "/v1/models")["models"]

    def model(self, model: str = "default") -> Dict[str, Any]:
        """One model's detail (`GET /v1/models/{id}`)."""
        return self._request("GET", f"/v1/models/{urllib.parse.quote(model, safe='')}")

    def uplift(
        self,
        rgb: Union[Sequence[Sequence[float]], np.ndarray],
        model: str = "default",
        encoding: str = "srgb",
        wavelengths: Optional[Sequence[float]] = None,
        full: bool = False,
    ) -> Union[np.ndarray, Dict[str, Any]]:
        """`(..., 3)` RGB → `(..., k)` float32 spectra from the service (`POST
        /v1/models/{id}/uplift`): encoding `srgb`, `linear` or `srgb8` (uint8 arrays are sent
        as srgb8); `wavelengths` as `(start, end, step)` nm (default 380–780 at 5). With `full`,
        the answer's dict instead (wavelengths, spectra, the constraint each colour hit)."""
        a = np.asarray(rgb)
        if a.ndim == 0 or a.shape[-1] != 3:
            raise ValueError(f"rgb must have shape (..., 3), not {a.shape}")
        if a.dtype == np.uint8:
            encoding = "srgb8"
        lead = a.shape[:-1]
        flat = a.reshape(-1, 3)
        body: Dict[str, Any] = {
            "rgb": flat.astype(np.int64 if encoding == "srgb8" else np.float64).tolist(),
            "encoding": encoding,
        }
        if wavelengths is not None:
            if len(wavelengths) != 3:
                raise ValueError("wavelengths must be (start, end, step) in nm")
            start, end, step = (float(v) for v in wavelengths)
            body["wavelengths"] = {"start": start, "end": end, "step": step}
        path = f"/v1/models/{urllib.parse.quote(model, safe='')}/uplift"
        answer = self._request("POST", path, body)
        if full:
            return answer
        spectra = np.asarray(answer["spectra"], dtype=np.float32)
        return spectra.reshape(*lead, len(answer["wavelengths"]))
