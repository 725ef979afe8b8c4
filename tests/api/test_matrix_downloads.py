"""Downloads of runs with several state spaces: a bicycle run keeps the state space of every speed,
format=mat without system= lists the systems in a 422 (never one of them silently), each system's
dslin.mat names its system in the file name, and every state matrix comes with its eigenvalues
(value, damping, natural frequency, dominant states) in the JSON."""

from __future__ import annotations

import io

import numpy as np

from models.linear import read_dslin

API = "/api/v1"


def _run(client, person, experiment, inputs):
    r = client.post(f"{API}/runs?wait=60", headers=person.headers,
                    json={"lab": "handling-linear", "experiment": experiment, "inputs": inputs})
    assert r.status_code == 201, r.text
    assert r.json()["status"] == "done", r.json()
    return r.json()["id"]


def test_every_system_of_a_run_downloads_under_its_own_name(client, people):
    alice = people["alice"]
    rid = _run(client, alice, "bicycle", {"speeds": [15, 20, 30], "points": 20})
    data = client.get(f"{API}/runs/{rid}/data", headers=alice.headers).json()
    a_names = [m["name"] for m in data["matrices"] if m["name"].startswith("A:")]
    assert a_names == ["A:bicycle 15 m/s", "A:bicycle 20 m/s", "A:bicycle 30 m/s"]
    eig = next(m for m in data["matrices"] if m["name"] == "A:bicycle 20 m/s")["eigen"]
    a = np.array(next(m for m in data["matrices"] if m["name"] == "A:bicycle 20 m/s")["values"])
    lam = np.linalg.eigvals(a)
    assert sorted(round(e["real"], 6) for e in eig) == sorted({round(float(z.real), 6) for z in lam if z.imag >= 0})
    assert all(0 < e["natural_frequency"] and e["dominant_states"] for e in eig)
    assert "eigen" not in next(m for m in data["matrices"] if m["name"] == "B:bicycle 20 m/s")

    r = client.get(f"{API}/runs/{rid}/data?format=mat", headers=alice.headers)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["fields"][0]["field"] == "system"
    assert all(s in r.text for s in ("bicycle 15 m/s", "bicycle 20 m/s", "bicycle 30 m/s"))

    r = client.get(f"{API}/runs/{rid}/data?format=mat&system=bicycle 30 m/s", headers=alice.headers)
    assert r.status_code == 200, r.text
    assert 'filename="dslin_bicycle_30_m_s.mat"' in r.headers["content-disposition"]
    a30 = next(m for m in data["matrices"] if m["name"] == "A:bicycle 30 m/s")["values"]
    np.testing.assert_array_equal(read_dslin(io.BytesIO(r.content)).A, np.array(a30))
