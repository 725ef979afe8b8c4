"""The awd-coupling lab's whole 1080 s cycle through POST /runs like every other lab: the
experiment's own run limits (above the test server's 120 s / 20 s), progress while it runs, a
decimated view for the browser and the full data as CSV."""

from __future__ import annotations

import csv
import io
import time

API = "/api/v1"


def test_whole_cycle_through_the_api_with_progress_and_csv(client, people):
    alice = people["alice"]
    r = client.post(f"{API}/runs", headers=alice.headers,
                    json={"lab": "awd-coupling", "experiment": "urban-cycle", "inputs": {"coupling_mode": "on-demand"}})
    assert r.status_code in (201, 202), r.text
    run_id = r.json()["id"]
    seen = []
    deadline = time.monotonic() + 900
    while time.monotonic() < deadline:
        body = client.get(f"{API}/runs/{run_id}", headers=alice.headers).json()
        seen.append(body["progress"])
        if body["status"] in ("done", "failed"):
            break
        time.sleep(0.5)
    assert body["status"] == "done", body
    assert any(0.0 < p < 1.0 for p in seen), seen  # progress was reported while it ran
    assert seen == sorted(seen)
    assert body["metrics"]["energy_balance_error"]["value"] < 1e-3

    # a decimated view for drawing: at most 2000 samples, the last one kept
    view = client.get(f"{API}/runs/{run_id}/data?signals=speed,speed_ref&max_points=2000", headers=alice.headers)
    assert view.status_code == 200, view.text
    ds = next(d for d in view.json()["datasets"] if d["name"] == "time")
    assert len(ds["x"]["values"]) <= 2000 and ds["x"]["values"][-1] == 1080.0
    assert ds["meta"]["decimated_from"] == 10801

    # the whole dataset as CSV: every sample of the cycle
    text = client.get(f"{API}/runs/{run_id}/data?format=csv&dataset=time&signals=speed,coupling_torque",
                      headers=alice.headers)
    assert text.status_code == 200 and text.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(text.text)))
    assert len(rows) - 1 == 10801
    assert float(rows[-1][0]) == 1080.0


def test_cycle_limits_and_bad_custom_cycle_are_422(client, people):
    alice = people["alice"]
    long_cycle = {"cycle": "custom", "custom_time": [0, 100, 1300], "custom_speed": [0, 5, 0]}
    r = client.post(f"{API}/runs", headers=alice.headers,
                    json={"lab": "awd-coupling", "experiment": "urban-cycle", "inputs": long_cycle})
    assert r.status_code == 422 and "1200" in r.text, r.text
    r = client.post(f"{API}/runs", headers=alice.headers,
                    json={"lab": "awd-coupling", "experiment": "urban-cycle",
                          "inputs": {"cycle": "custom", "custom_time": [0, 5, 3], "custom_speed": [0, 1, 0]}})
    assert r.status_code == 422 and "inputs.custom_time" in r.text and "increase" in r.text, r.text
    r = client.get(f"{API}/runs/1/data?max_points=1", headers=alice.headers)
    assert r.status_code == 422, r.text
