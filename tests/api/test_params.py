"""Per-student parameter sets (backend.params): get-or-create under concurrency, seeds, overrides,
manual values, CSV import and re-rolls (audited)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend import params
from backend.db.session import init_database
from backend.db.tables import Assignment, AuditEntry, Course, Membership, ParameterSetRow, Submission, User
from backend.errors import ApiError
from backend.security import derive_seed
from tests.api.test_grading import FAKE_LAB, brake_force, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"
SECRET = "test-secret"


@pytest.fixture
def client(app):
    # no run workers needed: skip the lifespan (and its process pool)
    return TestClient(app)


@pytest.fixture
def sm(settings):
    return init_database(settings.database_url)


@pytest.fixture
def world(sm, fake_lab):
    """A course with a teacher, three students and an assignment of the fake lab (ids only)."""
    with sm() as db:
        teacher = User(username="t", name="T", email="t@x", role="teacher", password_hash="-")
        students = [User(username=f"s{i}", name=f"S{i}", email=f"s{i}@x", role="student", password_hash="-")
                    for i in range(3)]
        outsider = User(username="out", name="Out", email="o@x", role="student", password_hash="-")
        course = Course(code="C1", title="c")
        db.add_all([teacher, *students, outsider, course])
        db.flush()
        db.add(Membership(course_id=course.id, user_id=teacher.id, role="teacher"))
        db.add_all([Membership(course_id=course.id, user_id=s.id, role="student") for s in students])
        a = Assignment(course_id=course.id, lab_id=FAKE_LAB.id, title="A1")
        db.add(a)
        db.commit()
        return {"teacher": teacher.id, "students": [s.id for s in students], "outsider": outsider.id,
                "course": course.id, "assignment": a.id}


def _count_sets(sm, assignment_id):
    with sm() as db:
        return db.scalar(select(func.count(ParameterSetRow.id)).where(ParameterSetRow.assignment_id == assignment_id))


# --------------------------------------------------------------------------------------------
# get-or-create
# --------------------------------------------------------------------------------------------


def test_twenty_concurrent_first_accesses_make_one_set(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        db.expunge(a)
    student = world["students"][0]
    barrier = threading.Barrier(20, timeout=30)
    seen, errors = [], []

    def first_access():
        try:
            barrier.wait()
            with sm() as db:  # each thread its own Session (and connection) on the file database
                row = params.get_or_create_parameter_set(db, SECRET, a, student)
                got = (row.id, dict(row.values), dict(row.reference_answers), row.seed)
                db.commit()
            seen.append(got)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(repr(exc))

    threads = [threading.Thread(target=first_access) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(seen) == 20
    assert len({s[0] for s in seen}) == 1
    assert all(s[1:] == seen[0][1:] for s in seen)
    assert _count_sets(sm, world["assignment"]) == 1


def test_concurrent_http_first_accesses(app, client, people, fake_lab):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "CC1", "title": "c"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "A"})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    barrier = threading.Barrier(20, timeout=30)
    bodies, errors = [], []

    def get_me():
        try:
            barrier.wait()
            resp = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers)
            assert resp.status_code == 200, resp.text
            bodies.append(resp.json()["parameters"])
        except Exception as exc:  # noqa: BLE001
            errors.append(repr(exc))

    threads = [threading.Thread(target=get_me) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(bodies) == 20 and all(b == bodies[0] for b in bodies)
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count(ParameterSetRow.id)).where(ParameterSetRow.assignment_id == aid)) == 1


def test_set_is_stored_with_seed_answers_and_version_and_never_regenerated(sm, world):
    student = world["students"][1]
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        row = params.get_or_create_parameter_set(db, SECRET, a, student)
        db.commit()
        first = (row.id, dict(row.values), row.seed)
        assert row.roll == 0 and row.source == "generated" and row.model_version == FAKE_LAB.version
        assert row.seed == derive_seed(SECRET, a.id, student, 0)
        # the values are exactly what the lab draws from a local generator seeded with it
        expected = FAKE_LAB.generate_parameters(np.random.default_rng(int(row.seed, 16)), {})
        assert row.values == expected
        assert row.reference_answers["brake_force"] == pytest.approx(brake_force(FAKE_LAB.validate_parameters(expected)))
        # on the generator grid and inside the ranges
        assert 1000 <= row.values["mass"] <= 2000 and row.values["mass"] % 10 == 0
        assert 0.5 <= row.values["friction"] <= 0.9
    with sm() as db:  # a reload: same row, same values, even if the lab's generator changed meanwhile
        a = db.get(Assignment, world["assignment"])
        a.parameter_overrides = {"mass": 1234.0}
        row = params.get_or_create_parameter_set(db, SECRET, a, student)
        assert (row.id, row.values, row.seed) == first


def test_seeds_differ_between_students_and_assignments(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        rows = [params.get_or_create_parameter_set(db, SECRET, a, s) for s in world["students"]]
        assert len({r.seed for r in rows}) == 3
        # different secret, different seed
        assert derive_seed("other", a.id, world["students"][0], 0) != rows[0].seed


def test_generate_all(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        params.get_or_create_parameter_set(db, SECRET, a, world["students"][0])
        assert params.generate_all(db, SECRET, a) == {"created": 2, "existing": 1}
        assert params.generate_all(db, SECRET, a) == {"created": 0, "existing": 3}
        db.commit()
    assert _count_sets(sm, world["assignment"]) == 3  # the teacher and the outsider get none


# --------------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------------


def test_overrides_fixed_and_range(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        a.parameter_overrides = params.validate_overrides(
            FAKE_LAB, {"mass": 1800, "speed": {"low": 11, "high": 12, "step": 0.5}})
        rows = [params.get_or_create_parameter_set(db, SECRET, a, s) for s in world["students"]]
    assert all(r.values["mass"] == 1800 for r in rows)
    assert all(r.values["speed"] in (11.0, 11.5, 12.0) for r in rows)


@pytest.mark.parametrize("overrides, field, words", [
    ({"nope": 1}, "parameter_overrides.nope", "unknown parameter 'nope'"),
    ({"mass": -5}, "parameter_overrides.mass", "greater than 0"),
    ({"mass": 1e9}, "parameter_overrides.mass", "allowed: > 0 and <= 50000 kg"),
    ({"mass": "heavy"}, "parameter_overrides.mass", "number"),
    ({"speed": {"low": 20, "high": 10, "step": 1}}, "parameter_overrides.speed", "low (20) is above high (10)"),
    ({"speed": {"low": 10, "high": 20, "step": 0}}, "parameter_overrides.speed", "step must be > 0"),
    ({"speed": {"low": 10, "high": 20, "step": -1}}, "parameter_overrides.speed", "step must be > 0"),
    ({"speed": {"low": 10, "high": 99, "step": 1}}, "parameter_overrides.speed.high", "allowed"),
    ({"speed": {"low": 10, "high": 20}}, "parameter_overrides.speed", "missing: step"),
    ({"speed": {"low": "a", "high": 20, "step": 1}}, "parameter_overrides.speed", "numbers"),
])
def test_bad_overrides_are_422_naming_the_field(overrides, field, words):
    with pytest.raises(ApiError) as e:
        params.validate_overrides(FAKE_LAB, overrides)
    assert e.value.status_code == 422
    fields = {f["field"]: f["message"] for f in e.value.fields}
    assert field in fields, fields
    assert words in fields[field]


# --------------------------------------------------------------------------------------------
# teacher changes: manual, import, re-roll
# --------------------------------------------------------------------------------------------


def _audit(sm, assignment_id):
    with sm() as db:
        return [(e.action, e.student_id, e.actor_id, e.details)
                for e in db.scalars(select(AuditEntry).where(AuditEntry.assignment_id == assignment_id)
                                    .order_by(AuditEntry.id))]


def test_set_manually_validates_recomputes_and_audits(sm, world):
    s0 = world["students"][0]
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        teacher = db.get(User, world["teacher"])
        row = params.set_manually(db, SECRET, a, s0, {"mass": 1000.0, "friction": 0.5}, teacher)
        assert row.source == "manual" and row.values["mass"] == 1000.0 and row.values["friction"] == 0.5
        assert row.reference_answers["brake_force"] == pytest.approx(1000 * 0.5 * 9.81)
        with pytest.raises(ApiError) as e:
            params.set_manually(db, SECRET, a, s0, {"friction": 7}, teacher)
        assert e.value.status_code == 422 and e.value.fields[0]["field"] == "values.friction"
        assert "allowed" in e.value.fields[0]["message"]
        with pytest.raises(ApiError) as e:
            params.set_manually(db, SECRET, a, s0, {"wheels": 4}, teacher)
        assert e.value.status_code == 422 and e.value.fields[0]["field"] == "values.wheels"
        with pytest.raises(ApiError) as e:
            params.set_manually(db, SECRET, a, world["outsider"], {"mass": 1000.0}, teacher)
        assert e.value.status_code == 404
        db.commit()
    entries = _audit(sm, world["assignment"])
    assert [(x[0], x[1], x[2]) for x in entries] == [("parameters.set", s0, world["teacher"])]
    assert entries[0][3]["changed"]["mass"]["to"] == 1000.0


def test_import_csv(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        teacher = db.get(User, world["teacher"])
        text = ("username;mass;friction\n"
                "s0;1200;0,6\n"       # semicolons and a decimal comma (a European spreadsheet)
                "s1;-3;0,6\n"         # out of bounds
                "out;1200;0,6\n"      # not a student of the course
                "s2;1300;\n"          # empty cell: keep the current friction
                "s2;1400;0,6\n")      # twice
        before_s2 = dict(params.get_or_create_parameter_set(db, SECRET, a, world["students"][2]).values)
        out = params.import_csv(db, SECRET, a, text, teacher)
        assert out["updated"] == ["s0", "s2"]
        lines = {e["line"]: e["message"] for e in out["errors"]}
        assert set(lines) == {3, 4, 6}
        assert "mass" in lines[3] and "greater than 0" in lines[3]
        assert "not a student" in lines[4] and "twice" in lines[6]
        r0 = params.current_parameter_set(db, a.id, world["students"][0])
        assert r0.values["mass"] == 1200 and r0.values["friction"] == 0.6 and r0.source == "import"
        assert r0.reference_answers["brake_force"] == pytest.approx(1200 * 0.6 * 9.81)
        r2 = params.current_parameter_set(db, a.id, world["students"][2])
        assert r2.values["mass"] == 1300 and r2.values["friction"] == before_s2["friction"]
        db.commit()
    assert [x[0] for x in _audit(sm, world["assignment"])] == ["parameters.import", "parameters.import"]


def test_import_csv_bad_header(sm, world):
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        teacher = db.get(User, world["teacher"])
        for text, words in [("", "empty"), ("name,mass\nx,1\n", "username"), ("username,wheels\ns0,4\n", "wheels")]:
            with pytest.raises(ApiError) as e:
                params.import_csv(db, SECRET, a, text, teacher)
            assert e.value.status_code == 422 and words in str(e.value.detail)


def test_reroll_one_and_all_keeps_submissions_and_audits(sm, world):
    s0, s1, s2 = world["students"]
    with sm() as db:
        a = db.get(Assignment, world["assignment"])
        teacher = db.get(User, world["teacher"])
        rows = {s: params.get_or_create_parameter_set(db, SECRET, a, s) for s in (s0, s1)}
        old = {s: (dict(r.values), r.seed) for s, r in rows.items()}
        db.add(Submission(assignment_id=a.id, student_id=s0, parameter_set_id=rows[s0].id, attempt=1, roll=0,
                          raw_answers={}, parsed_answers={}, results={}, score=0.5))
        db.commit()
        (r,) = params.reroll(db, SECRET, a, s0, teacher)
        assert r.roll == 1 and r.seed == derive_seed(SECRET, a.id, s0, 1) and r.seed != old[s0][1]
        assert r.values != old[s0][0]
        assert r.reference_answers == FAKE_LAB.reference_answers(r.values)
        everyone = params.reroll(db, SECRET, a, None, teacher)
        assert {x.student_id: x.roll for x in everyone} == {s0: 2, s1: 1, s2: 0}  # s2 just got a first set
        with pytest.raises(ApiError) as e:
            params.reroll(db, SECRET, a, world["outsider"], teacher)
        assert e.value.status_code == 404
        db.commit()
        sub = db.scalar(select(Submission).where(Submission.student_id == s0))
        assert sub.roll == 0 and sub.parameter_set_id == rows[s0].id  # kept, marked with its roll
    entries = _audit(sm, world["assignment"])
    assert [(x[0], x[1]) for x in entries] == [("parameters.reroll", s0), ("parameters.reroll", s0),
                                               ("parameters.reroll", s1)]
    assert entries[0][3]["before"]["values"] == old[s0][0] and entries[0][3]["to_roll"] == 1


def test_visible_values_drop_hidden_parameters():
    values = FAKE_LAB.default_parameters()
    assert "friction" not in params.visible_values(FAKE_LAB, values)
    specs = params.visible_specs_with_values(FAKE_LAB, values)
    assert [s["name"] for s in specs] == ["mass", "speed"] and specs[0]["value"] == 1500.0



def test_overrides_valid_alone_but_not_together_are_422():
    from pydantic import model_validator

    from labs.base import Lab, ParameterSet, param

    class Pair(ParameterSet):
        low: float = param(1.0, unit="m", description="a", ge=0, le=10, gen=(0, 4, 1))
        high: float = param(5.0, unit="m", description="b", ge=0, le=10, gen=(5, 9, 1))

        @model_validator(mode="after")
        def _ordered(self):
            if self.low > self.high:
                raise ValueError("low must not exceed high")
            return self

    lab = Lab(id="pair", title="p", summary="s", version="1", parameters=Pair, experiments=[], tasks=[])
    assert params.validate_overrides(lab, {"low": 3}) == {"low": 3}
    with pytest.raises(ApiError) as e:
        params.validate_overrides(lab, {"low": 9, "high": 2})
    assert e.value.status_code == 422 and "low must not exceed high" in str(e.value.detail)


def test_answers_of_an_older_model_version_are_recomputed_before_grading(app, client, people, fake_lab):
    """A lab version change moves its reference answers (awd-coupling 3's coupling law): a set stored by
    the older version is recomputed on the student's next access, values kept, audited, and a submission
    is graded against the new answers, never the stale ones."""
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "CV1", "title": "c"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "A"})
    aid = r.json()["id"]
    assert client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).status_code == 200
    with app.state.sessionmaker() as db:
        row = db.scalar(select(ParameterSetRow).where(ParameterSetRow.assignment_id == aid))
        values, right = dict(row.values), dict(row.reference_answers)
        row.model_version = "6"  # as the older model stored it
        row.reference_answers = {**right, "brake_force": right["brake_force"] * 2}
        db.commit()
    ok = client.post(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers,
                     json={"answers": {"brake_force": f"{right['brake_force']} N"}})
    assert ok.status_code == 201, ok.text
    with app.state.sessionmaker() as db:
        row = db.scalar(select(ParameterSetRow).where(ParameterSetRow.assignment_id == aid))
        assert row.model_version == FAKE_LAB.version and row.values == values and row.reference_answers == right
        entry = db.scalar(select(AuditEntry).where(AuditEntry.action == "parameters.references_recomputed"))
        assert entry.details["from_version"] == "6" and entry.details["to_version"] == FAKE_LAB.version
    assert ok.json()["results"]["brake_force"]["correct"]


def test_a_stale_set_is_recomputed_once_for_concurrent_opens(app, client, people, fake_lab, monkeypatch):
    """Two tabs (here 6 requests) opened together after a model upgrade share one recomputation of the
    set's reference answers (params.refresh_once), as first draws do; each gets the fresh answers."""
    import threading
    import time

    from backend import reference_pool

    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "CV2", "title": "c"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    aid = client.post(f"{API}/courses/{cid}/assignments", headers=people["teacher"].headers,
                      json={"lab": FAKE_LAB.id, "title": "A"}).json()["id"]
    assert client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).status_code == 200
    with app.state.sessionmaker() as db:
        row = db.scalar(select(ParameterSetRow).where(ParameterSetRow.assignment_id == aid))
        right = dict(row.reference_answers)
        row.model_version, row.reference_answers = "6", {**right, "brake_force": 1.0}
        db.commit()
    calls = []
    original = reference_pool.reference_answers

    def slow(lab, values):
        calls.append(1)
        time.sleep(0.5)  # long enough that every request below asks while it runs
        return original(lab, values)

    monkeypatch.setattr(reference_pool, "reference_answers", slow)
    codes = []
    with TestClient(app) as served:  # one event loop for every request, as in a server (this file's client has none)
        def open_me():
            codes.append(served.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).status_code)

        threads = [threading.Thread(target=open_me) for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
    assert codes == [200] * 6 and len(calls) == 1, (codes, calls)
    with app.state.sessionmaker() as db:
        row = db.scalar(select(ParameterSetRow).where(ParameterSetRow.assignment_id == aid))
        assert row.reference_answers == right and row.model_version == FAKE_LAB.version
        assert len(db.scalars(select(AuditEntry).where(AuditEntry.action == "parameters.references_recomputed")).all()) == 1
