"""The platforms' key sets (JWKS), cached per process, fetched outside the admission gate.

Without this every launch fetched the platform's JWKS before its signature was checked, with the
request's admission slot (and a worker thread) held throughout: a slow JWKS URL and a few launches
with bad signatures held every slot (issue 20, finding 4). pylti1p3 has a cache hook
(``set_public_key_caching``) but it stores in the launch storage (a database row per fetch) and has no
refetch on an unknown key id and no timeout of its own, so this is hand-written:

- one key set per JWKS URL, kept ``TTL_S``; fetched again early when a token names a key id the set
  does not have (the platform rotated its key), but at most once per ``REFETCH_MIN_INTERVAL_S`` (a
  stream of made-up key ids costs the platform one request, not one per launch); a platform whose
  JWKS fails is asked again after that interval, not at every launch;
- fetches run on a small pool of their own (``FETCH_THREADS``) with a short timeout, one at a time per
  URL (concurrent launches wait for the same fetch); the launch route awaits it with its admission
  slot given back (:func:`backend.admission.without_slot`), holding no thread and no connection.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import requests
from pylti1p3.exception import LtiException

TTL_S = 3600.0
REFETCH_MIN_INTERVAL_S = 30.0
FETCH_TIMEOUT_S = 3.0  # a platform's JWKS is a small static document: a slow one fails the launch quickly
FETCH_THREADS = 4


class KeySetCache:
    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self._lock = threading.Lock()
        self._sets: dict[str, tuple[dict, float]] = {}  # url -> (key set, fetched at)
        self._tried: dict[str, float] = {}  # url -> when the last fetch started
        self._inflight: dict[str, Future] = {}
        self._errors: dict[str, LtiException] = {}  # url -> why its last fetch failed
        self._kid_refetch: dict[str, float] = {}  # url -> when an unknown kid last made it fetch again
        self._pool = ThreadPoolExecutor(max_workers=FETCH_THREADS, thread_name_prefix="vdlab-jwks")

    def cached(self, url: str) -> dict | None:
        with self._lock:
            entry = self._sets.get(url)
        return entry[0] if entry and self._clock() - entry[1] < TTL_S else None

    def needs_fetch(self, url: str, kid: Any) -> bool:
        with self._lock:
            entry = self._sets.get(url)
            recently_tried = self._clock() - self._tried.get(url, -1e18) < REFETCH_MIN_INTERVAL_S
            if entry is None or self._clock() - entry[1] >= TTL_S:
                return not (recently_tried and url in self._errors)  # a failing platform: once per interval
            if kid is None or any(k.get("kid") == kid for k in entry[0].get("keys", []) if isinstance(k, dict)):
                return False
            # an unknown kid: the first one since the last such refetch is fetched (a rotated key), and
            # this call claims it, so the next unknown kids within the interval use the set as it is
            if self._clock() - self._kid_refetch.get(url, -1e18) < REFETCH_MIN_INTERVAL_S:
                return False
            self._kid_refetch[url] = self._clock()
            return True

    def fetch(self, url: str, http: requests.Session) -> Future:
        """The (shared) fetch of this URL, started now unless one is under way."""
        with self._lock:
            running = self._inflight.get(url)
            if running is not None:
                return running
            self._tried[url] = self._clock()
            future = self._pool.submit(self._get, url, http)
            self._inflight[url] = future
        future.add_done_callback(lambda _f: self._done(url))
        return future

    def _done(self, url: str) -> None:
        with self._lock:
            self._inflight.pop(url, None)

    def _get(self, url: str, http: requests.Session) -> dict:
        try:
            keys = self._download(url, http)
        except LtiException as exc:
            with self._lock:
                self._errors[url] = exc
            raise
        with self._lock:
            self._sets[url] = (keys, self._clock())
            self._errors.pop(url, None)
        return keys

    @staticmethod
    def _download(url: str, http: requests.Session) -> dict:
        try:
            response = http.get(url, timeout=FETCH_TIMEOUT_S)
        except requests.RequestException as exc:
            raise LtiException(f"the platform's key set {url} did not answer: {exc}") from None
        if not response.ok:
            raise LtiException(f"the platform's key set {url} answered {response.status_code}")
        try:
            keys = response.json()
        except ValueError:
            raise LtiException(f"the platform's key set {url} is not JSON") from None
        if not isinstance(keys, dict) or not isinstance(keys.get("keys"), list):
            raise LtiException(f"the platform's key set {url} has no list of keys")
        return keys

    def key_set(self, url: str, kid: Any, http: requests.Session) -> dict:
        """For the signature check: the cached set (fetched now, blocking, only when the route did not)."""
        if self.needs_fetch(url, kid):
            try:
                return self.fetch(url, http).result(timeout=FETCH_TIMEOUT_S * 2)
            except LtiException:
                pass  # a set fetched before may still hold the key
        cached = self.cached(url)
        if cached is not None:
            return cached
        with self._lock:
            raise self._errors.get(url) or LtiException(f"the platform's key set {url} could not be fetched")


def key_set_cache(state: Any) -> KeySetCache:
    """The app's cache (``app.state.lti_key_sets``)."""
    cache = getattr(state, "lti_key_sets", None)
    if cache is None:
        cache = state.lti_key_sets = KeySetCache()
    return cache
