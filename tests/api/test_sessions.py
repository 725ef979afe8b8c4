"""The request's database session commits before the response is sent."""

from fastapi.testclient import TestClient
from sqlalchemy.orm import Session


def test_a_failed_commit_is_an_error_response_not_a_lost_write(app, client, people, monkeypatch):
    teacher = people["teacher"]
    client = TestClient(app, raise_server_exceptions=False)

    def failing_commit(self):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Session, "commit", failing_commit)
    r = client.post("/api/v1/courses", json={"code": "LOST1", "title": "Never stored"}, headers=teacher.headers)
    monkeypatch.undo()
    # Had the commit run after the response, the client would have seen 201 for a course that does not exist.
    assert r.status_code == 500
    assert r.json()["error"]["code"] == "internal"
    listed = client.get("/api/v1/courses", headers=teacher.headers).json()
    assert all(c["code"] != "LOST1" for c in listed)


def test_a_write_is_visible_to_the_next_request(client, people):
    teacher = people["teacher"]
    for i in range(5):
        r = client.post("/api/v1/courses", json={"code": f"SEEN{i}", "title": "Seen"}, headers=teacher.headers)
        assert r.status_code == 201, r.text
        assert client.get(f"/api/v1/courses/{r.json()['id']}", headers=teacher.headers).status_code == 200
