"""LMS roles -> vdlab course roles (issue 21, finding 1 and 2), against the test LMS sending roles as
Canvas does: the course role comes from the context (membership) roles only; institution and system
roles (Canvas's ``institution/person#Instructor`` for anyone who teaches any course) never raise it;
a Mentor (observer) sees the assignment and never submits, and no score goes to the LMS for them."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from backend.db.tables import LtiScoreSend, Membership, User
from backend.lti import identity
from tests.api import lti_platform as lp
from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.api.test_lti import API, browser, csrf, launch, platform  # noqa: F401 (fixture)

M, SUB, INST, SYS = lp.ROLE, lp.SUB_ROLE, lp.INSTITUTION_ROLE, lp.SYSTEM_ROLE


@pytest.mark.parametrize("roles, expected", [
    ([M + "Learner"], "student"),
    (["Learner"], "student"),  # the short form (NRPS, some platforms)
    ([M + "Instructor"], "teacher"),
    (["Instructor"], "teacher"),
    ([SUB + "Instructor#TeachingAssistant"], "teacher"),  # a sub-role: its principal role counts
    (["TeachingAssistant"], "teacher"),
    ([M + "ContentDeveloper"], "teacher"),
    ([M + "Administrator"], "teacher"),
    (["urn:lti:role:ims/lis/Instructor/TeachingAssistant"], "teacher"),  # LTI 1.1 URN in an NRPS answer
    ([M + "Mentor"], "observer"),
    ([SUB + "Mentor#Advisor"], "observer"),
    ([M + "Learner", M + "Mentor"], "student"),  # the highest wins
    ([SUB + "Learner#ExternalLearner"], "student"),
    # institution and system roles never raise a course role
    ([M + "Learner", INST + "Instructor"], "student"),
    ([M + "Learner", INST + "Administrator", SYS + "Administrator"], "student"),
    ([M + "Mentor", INST + "Faculty", SYS + "SysAdmin"], "observer"),
    ([INST + "Instructor"], "observer"),  # no context role: nothing says they may submit
    ([], "observer"),
    (["http://purl.imsglobal.org/vocab/lti/system/person#TestUser", M + "Learner"], "student"),
])
def test_course_role_from_context_roles_only(roles, expected):
    assert identity.course_role(roles) == expected


@pytest.mark.parametrize("roles", [
    lp.canvas_roles("Learner", teaches_somewhere=True),  # teaches another course, a student here
    lp.canvas_roles("Learner", account_admin=True),  # an account admin enrolled as a student
])
def test_an_institution_role_does_not_make_a_course_teacher(app, platform, fake_lab, roles):  # noqa: F811
    b = browser(app)
    r, _t, _a = launch(b, platform, lp.unique_sub(), roles)
    assert r.status_code == 303, r.text
    me = b.get(f"{API}/auth/me").json()
    assert me["role"] == "student"
    with app.state.sessionmaker() as db:
        assert db.scalar(select(Membership.role).where(Membership.user_id == me["id"])) == "student"
    course_id = int(r.headers["location"].rsplit("/", 1)[-1])
    assert b.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(b)).status_code == 403


def test_canvas_teaching_assistant_and_teacher_are_course_teachers(app, platform):
    b = browser(app)
    r, _t, _a = launch(b, platform, lp.unique_sub(), lp.canvas_roles("Instructor#TeachingAssistant"))
    assert r.status_code == 303, r.text
    assert b.get(f"{API}/auth/me").json()["role"] == "teacher"


def test_mentor_sees_the_assignment_never_submits_and_no_score_goes(app, client, people, platform, fake_lab):  # noqa: F811
    app.state.lti_send_in_background = False
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-m", lp.canvas_roles("Instructor"), message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    aid = teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher),
                       json={"lab": FAKE_LAB.id}).json()["assignment_id"]

    parent = browser(app)
    r, _t, _a = launch(parent, platform, "p-m", lp.canvas_roles("Mentor"), custom={"assignment_id": str(aid)})
    assert r.status_code == 303 and r.headers["location"] == f"/#/assignments/{aid}", r.text
    assert parent.get(f"{API}/auth/me").json()["role"] == "student"  # the global role of a new account
    mine = parent.get(f"{API}/assignments/{aid}/me")
    assert mine.status_code == 200, mine.text  # sees the assignment
    assert mine.json()["assignment"]["id"] == aid
    r = parent.post(f"{API}/assignments/{aid}/submissions", headers=csrf(parent), json={"answers": {"stop_time": "1 s"}})
    assert r.status_code == 403, r.text
    assert r.json()["error"]["code"] == "observer_read_only"
    assert "Mentor" in r.json()["error"]["message"] and "only students submit" in r.json()["error"]["message"]
    with app.state.sessionmaker() as db:
        parent_id = db.scalar(select(User.id).where(User.name == "Person p-m"))
        assert db.scalar(select(Membership.role).where(Membership.user_id == parent_id)) == "observer"
        assert db.scalars(select(LtiScoreSend)).all() == []
    course = parent.get(f"{API}/courses").json()
    assert [c["my_role"] for c in course] == ["observer"]
    # the roster lists them as an observer (the teacher sees who is what)
    course_id = course[0]["id"]
    members = client.get(f"{API}/courses/{course_id}/members", headers=people["admin"].headers)
    assert members.status_code == 200, members.text
    assert {m["role"] for m in members.json()} >= {"teacher", "observer"}


def test_roster_sync_takes_context_roles_only(app, platform):
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-r", lp.canvas_roles("Instructor"))
    course_id = int(r.headers["location"].rsplit("/", 1)[-1])
    platform.members = [lp.Member("t-r", "Teacher", lp.canvas_roles("Instructor")),
                        lp.Member("s-r1", "Also teaches elsewhere", lp.canvas_roles("Learner", teaches_somewhere=True)),
                        lp.Member("s-r2", "Short form", ["Learner"]),
                        lp.Member("o-r3", "Parent", [lp.ROLE + "Mentor"]),
                        lp.Member("ta-r4", "TA", [lp.SUB_ROLE + "Instructor#TeachingAssistant"])]
    r = teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    assert r.status_code == 200, r.text
    with app.state.sessionmaker() as db:
        q = select(User.name, Membership.role).join(Membership, Membership.user_id == User.id) \
            .where(Membership.course_id == course_id)
        roles = {name: role for name, role in db.execute(q)}
    assert roles == {"Teacher": "teacher", "Also teaches elsewhere": "student", "Short form": "student",
                     "Parent": "observer", "TA": "teacher"}
