"""An observer (LMS Mentor) sees the progress of the students the LMS names as theirs (issue 21): the
launch's ``role_scope_mentor`` claim (LTI 1.3 core 5.4.4, the mentees' LMS user ids) is kept per
course and observer and replaced at every launch; ``GET /assignments/{id}/mentees`` gives the
gradebook's rows of those students only, without their answers; nobody else's, and nothing for other
roles. Against the test LMS (tests/api/lti_platform.py)."""

from __future__ import annotations

from sqlalchemy import select

from backend.db.tables import LtiMentee
from tests.api import lti_platform as lp
from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.api.test_lti import API, browser, csrf, launch, platform  # noqa: F401 (fixture)

MENTOR = lp.CLAIM + "role_scope_mentor"


def _assignment(app, platform) -> int:
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-men", lp.canvas_roles("Instructor"), message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    return teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher),
                        json={"lab": FAKE_LAB.id}).json()["assignment_id"]


def _student(app, platform, sub: str, aid: int, answer: str | None = None):
    b = browser(app)
    r, _t, _a = launch(b, platform, sub, lp.canvas_roles("Learner"), custom={"assignment_id": str(aid)})
    assert r.status_code == 303, r.text
    if answer is not None:
        r = b.post(f"{API}/assignments/{aid}/submissions", headers=csrf(b), json={"answers": {"stop_time": answer}})
        assert r.status_code == 201, r.text
    return b


def _observer(app, platform, aid: int, mentees, sub: str = "p-men"):
    b = browser(app)
    claims = {} if mentees is None else {MENTOR: mentees}
    r, _t, _a = launch(b, platform, sub, lp.canvas_roles("Mentor"), custom={"assignment_id": str(aid)}, **claims)
    assert r.status_code == 303, r.text
    return b


def test_an_observer_sees_their_mentees_progress_and_nobody_elses(app, platform, fake_lab):  # noqa: F811
    app.state.lti_send_in_background = False
    aid = _assignment(app, platform)
    _student(app, platform, "s-kid", aid, answer="1 s")  # a mentee who submitted
    _student(app, platform, "s-kid2", aid)  # a mentee who only opened the assignment
    _student(app, platform, "s-other", aid, answer="2 s")  # a classmate nobody named
    parent = _observer(app, platform, aid, ["s-kid", "s-kid2", "s-not-yet"])

    assert parent.get(f"{API}/assignments/{aid}").json()["my_role"] == "observer"
    r = parent.get(f"{API}/assignments/{aid}/mentees")
    assert r.status_code == 200, r.text
    book = r.json()
    rows = {row["student"]["name"]: row for row in book["rows"]}
    assert set(rows) == {"Person s-kid", "Person s-kid2"}  # the classmate is not there
    assert book["not_here"] == 1  # s-not-yet has not opened vdlab
    assert book["tasks"] == [t.id for t in FAKE_LAB.tasks]
    kid = rows["Person s-kid"]
    assert kid["attempts"] == 1 and kid["tasks"]["stop_time"]["correct"] is not None
    assert all(cell["answer"] is None for row in book["rows"] for cell in row["tasks"].values())  # no answers
    assert rows["Person s-kid2"]["attempts"] == 0

    # the LMS is the truth at every launch: a new list replaces the old, none clears it
    parent = _observer(app, platform, aid, ["s-kid2"])
    assert [row["student"]["name"] for row in parent.get(f"{API}/assignments/{aid}/mentees").json()["rows"]] == \
        ["Person s-kid2"]
    parent = _observer(app, platform, aid, None)
    assert parent.get(f"{API}/assignments/{aid}/mentees").json() == {**book, "rows": [], "not_here": 0}


def test_only_observers_have_mentees(app, platform, fake_lab):  # noqa: F811
    aid = _assignment(app, platform)
    kid = _student(app, platform, "s-kid3", aid)
    # a student whose launch carries the claim too (a platform that sends it for everyone): no mentees
    b = browser(app)
    r, _t, _a = launch(b, platform, "s-peer", lp.canvas_roles("Learner"), custom={"assignment_id": str(aid)},
                       **{MENTOR: ["s-kid3"]})
    assert r.status_code == 303, r.text
    for who in (b, kid):
        r = who.get(f"{API}/assignments/{aid}/mentees")
        assert r.status_code == 403, r.text
    teacher = browser(app)
    launch(teacher, platform, "t-men", lp.canvas_roles("Instructor"))
    assert teacher.get(f"{API}/assignments/{aid}/mentees").status_code == 403
    with app.state.sessionmaker() as db:
        assert db.scalars(select(LtiMentee)).all() == []


def test_a_mentee_named_who_teaches_here_is_not_shown(app, platform, fake_lab):  # noqa: F811
    aid = _assignment(app, platform)  # t-men teaches the course
    parent = _observer(app, platform, aid, ["t-men"])
    book = parent.get(f"{API}/assignments/{aid}/mentees").json()
    assert book["rows"] == [] and book["not_here"] == 1


def test_a_malformed_mentor_claim_is_ignored_not_a_500(app, platform, fake_lab):  # noqa: F811
    aid = _assignment(app, platform)
    _student(app, platform, "s-kid4", aid)
    for claim in ("s-kid4", {"a": 1}, [1, None, {"x": 2}, "", "x" * 300, "s-kid4", "s-kid4"], [None] * 10):
        parent = _observer(app, platform, aid, claim)
        r = parent.get(f"{API}/assignments/{aid}/mentees")
        assert r.status_code == 200, r.text
        names = [row["student"]["name"] for row in r.json()["rows"]]
        assert names == (["Person s-kid4"] if isinstance(claim, list) and "s-kid4" in claim else []), claim
