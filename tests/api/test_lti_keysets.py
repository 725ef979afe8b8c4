"""The platforms' key sets and the login state (issue 20, finding 4): the JWKS is fetched once per
platform and process (again on an unknown key id, at most once per interval), with no admission slot
held while it is fetched; a launch that fails consumes nothing; login-initiation state lasts minutes
and a client address keeps a bounded number of them."""

from __future__ import annotations

import threading
import time
from datetime import datetime, timedelta, timezone

import jwt as pyjwt
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.db.tables import LtiLaunchState, LtiUser
from backend.lti import launch as lti_launch
from tests.api import lti_platform as lp
from tests.api.test_lti import API, _reject, browser, launch, platform  # noqa: F401 (fixture)


def jwks_fetches(p: lp.TestPlatform) -> int:
    return p.requests_seen.count("GET /jwks")


def test_key_set_fetched_once_for_many_launches(app, platform):
    for _ in range(4):
        r, _t, _a = launch(browser(app), platform, lp.unique_sub(), [lp.ROLE + "Learner"])
        assert r.status_code == 303, r.text
    assert jwks_fetches(platform) == 1


def test_rotated_key_is_fetched_again_made_up_kids_are_not(app, platform):
    r, _t, _a = launch(browser(app), platform, lp.unique_sub(), [lp.ROLE + "Learner"])
    assert r.status_code == 303 and jwks_fetches(platform) == 1
    platform.rotate_key("platform-key-2")  # an unknown kid: fetched again, the launch goes through
    r, _t, _a = launch(browser(app), platform, lp.unique_sub(), [lp.ROLE + "Learner"])
    assert r.status_code == 303, r.text
    assert jwks_fetches(platform) == 2
    for i in range(5):  # a stream of made-up kids: no fetch each (at most one per refetch interval)
        b = browser(app)
        auth = lp.start_login(b)
        token = pyjwt.encode(pyjwt.decode(platform.id_token(auth["nonce"], "s-k", [lp.ROLE + "Learner"]),
                                          options={"verify_signature": False}),
                             platform.private_pem, algorithm="RS256", headers={"kid": f"made-up-{i}"})
        r = b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
        assert "Unable to find public key" in _reject(b, r)
    assert jwks_fetches(platform) == 2


def test_no_admission_slot_held_while_the_key_set_is_fetched(app, platform):
    gate = app.state.admission
    in_fetch, release = threading.Event(), threading.Event()
    seen = {}

    def slow_platform():
        in_fetch.set()
        release.wait(20)

    platform.on_jwks = slow_platform
    b = browser(app)
    auth = lp.start_login(b)
    token = platform.id_token(auth["nonce"], lp.unique_sub(), [lp.ROLE + "Learner"])
    worker = threading.Thread(target=lambda: seen.setdefault("r", b.post(
        f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)))
    worker.start()
    try:
        assert in_fetch.wait(20)
        for _ in range(100):  # bounded: the slot is given back before the fetch starts
            if gate.busy == 0:
                break
            time.sleep(0.05)
        assert gate.busy == 0  # the launch waits for the platform holding no slot
        assert TestClient(app).get(f"{API}/health").status_code == 200
    finally:
        release.set()
        worker.join(30)
    assert seen["r"].status_code == 303, seen["r"].text


def test_a_failed_launch_consumes_nothing(app, platform):
    b = browser(app)
    auth = lp.start_login(b)
    other_key, _jwk = lp.new_key()
    forged = platform.id_token(auth["nonce"], "s-f", [lp.ROLE + "Learner"], key_pem=other_key)
    r = b.post(f"{API}/lti/launch", data={"id_token": forged, "state": auth["state"]}, follow_redirects=False)
    _reject(b, r)
    with app.state.sessionmaker() as db:
        assert db.scalar(select(LtiUser).where(LtiUser.sub == "s-f")) is None
    # the real launch with the same login state and nonce still goes through
    token = platform.id_token(auth["nonce"], "s-f", [lp.ROLE + "Learner"])
    r = b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
    assert r.status_code == 303, r.text


def test_login_state_expires_in_minutes(app, platform):
    lp.start_login(browser(app))
    with app.state.sessionmaker() as db:
        latest = db.scalar(select(func.max(LtiLaunchState.expires_at)))
    latest = latest if latest.tzinfo else latest.replace(tzinfo=timezone.utc)
    assert latest - datetime.now(timezone.utc) <= timedelta(seconds=lti_launch.LOGIN_STATE_TTL_S + 5)
    assert lti_launch.LOGIN_STATE_TTL_S <= 15 * 60


def test_login_states_bounded_per_client_address(app, platform, monkeypatch):
    monkeypatch.setattr(lti_launch, "LOGIN_STATES_PER_ADDRESS", 3)
    crowd = TestClient(app, client=("203.0.113.7", 5000), headers={"Accept": "application/json"})
    for _ in range(3):
        lp.start_login(crowd)
    r = crowd.get(f"{API}/lti/login", params={"iss": lp.ISSUER, "login_hint": "h", "client_id": lp.CLIENT_ID},
                  follow_redirects=False)
    assert r.status_code == 429 and r.headers["retry-after"] == "60", r.text
    assert r.json()["error"]["code"] == "lti_login_limit"
    lp.start_login(TestClient(app, client=("198.51.100.2", 5000)))  # another address is not affected


def test_cache_refetch_interval_and_failures_unit():
    from backend.lti import keysets

    now = [1000.0]
    cache = keysets.KeySetCache(clock=lambda: now[0])

    class Http:
        calls = 0
        fail = False

        def get(self, url, timeout):
            Http.calls += 1
            assert timeout == keysets.FETCH_TIMEOUT_S
            if Http.fail:
                import requests
                raise requests.ConnectionError("down")

            class R:
                ok, status_code = True, 200

                @staticmethod
                def json():
                    return {"keys": [{"kid": "a"}]}
            return R()

    http = Http()
    assert cache.key_set("u", "a", http)["keys"][0]["kid"] == "a" and Http.calls == 1
    assert cache.key_set("u", "a", http) and Http.calls == 1  # cached
    cache.key_set("u", "zz", http)
    assert Http.calls == 2  # unknown kid: fetched again
    cache.key_set("u", "zz", http)
    assert Http.calls == 2  # not again within the interval
    now[0] += keysets.TTL_S + 1
    Http.fail = True
    try:
        cache.key_set("u", "a", http)
    except Exception as exc:  # noqa: BLE001
        assert "did not answer" in str(exc)
    else:
        raise AssertionError("a failing platform with an expired set must refuse")
    assert Http.calls == 3
    assert not cache.needs_fetch("u", "a")  # a failing platform is asked once per interval
