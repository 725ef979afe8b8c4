"""LMS people and courses -> vdlab accounts, courses and course roles (launch and roster sync).

- A person is an ``(platform, sub)``; the first time one comes, a vdlab account is made for them
  (username ``lti<platform>-<sub>``, cut to the username rule) with a random password nobody is told:
  they sign in through the LMS. Name and email follow the LMS on every launch.
- A context (LMS course) is mapped to one vdlab course, made on first launch (code from the LMS's
  label when free, else ``LTI<platform>-<context>``).
- Roles (LIS v2): the course role comes from the *context* (membership) roles only, in the long form
  (``http://purl.imsglobal.org/vocab/lis/v2/membership#Instructor``), as a sub-role
  (``.../membership/Instructor#TeachingAssistant``: its principal role counts) or in the short form
  (``Instructor``, what NRPS and some platforms send). Institution and system roles
  (``.../institution/person#Instructor``: Canvas sends it for anyone who teaches *any* course) never
  give a course role. Instructor, Administrator, ContentDeveloper, TeachingAssistant -> teacher;
  Learner, Member, Manager, Officer -> student; Mentor (an observer, e.g. a parent) alone -> observer
  (sees the assignment, never submits: nothing is graded or sent for them); no context role -> observer
  too (nothing says they may submit). The highest wins (teacher > student > observer). The LMS is the
  truth for the course role at each launch and roster sync; the global role of a new account is
  teacher for a course teacher, student otherwise. The table is in docs/LTI.md.
- Mentees: an observer's launch may name the students they mentor (``role_scope_mentor``); kept per
  course and observer (:func:`remember_mentees`), read by :func:`mentees` for their progress.
"""

from __future__ import annotations

import hashlib
import re
from typing import Any, Iterable

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend import accounts
from backend.db.races import create_or_winner
from backend.db.tables import Course, LtiContext, LtiMentee, LtiPlatform, LtiUser, Membership, User
from backend.security import unusable_password_hash

# Hand-written, not pylti1p3's roles.py: its StudentRole/StaffRole count institution roles, and it reads
# a sub-role (membership/Mentor#X) by its sub-role name alone, without the principal role it belongs to.
MEMBERSHIP_PREFIX = "http://purl.imsglobal.org/vocab/lis/v2/membership"
LTI11_CONTEXT_PREFIX = "urn:lti:role:ims/lis/"  # LTI 1.1 context role URNs, still in some NRPS answers
TEACHER_ROLES = frozenset({"Instructor", "Administrator", "ContentDeveloper", "TeachingAssistant"})
STUDENT_ROLES = frozenset({"Learner", "Member", "Manager", "Officer"})
OBSERVER_ROLES = frozenset({"Mentor"})
OBSERVER = "observer"  # the course role of a read-only member (LMS Mentor): sees, never submits
MAX_MENTEES = 500  # LMS ids kept per observer and course (a parent has a few; an advisor a cohort)
_RANK = {"teacher": 3, "student": 2, OBSERVER: 1}


def context_role(role: Any) -> str | None:
    """The principal context role named by one LTI role ("Instructor", "Learner", ...), or None when the
    role is not a context role (institution, system, LTI system person roles, or unknown)."""
    text = str(role or "").strip()
    if text.startswith(MEMBERSHIP_PREFIX + "#"):
        return text[len(MEMBERSHIP_PREFIX) + 1:] or None
    if text.startswith(MEMBERSHIP_PREFIX + "/"):  # a sub-role: membership/<principal>#<sub-role>
        principal, sep, _sub = text[len(MEMBERSHIP_PREFIX) + 1:].partition("#")
        return principal if sep and principal else None
    if text.startswith(LTI11_CONTEXT_PREFIX):  # urn:lti:role:ims/lis/Instructor[/TeachingAssistant]
        return text[len(LTI11_CONTEXT_PREFIX):].split("/", 1)[0] or None
    if re.fullmatch(r"[A-Za-z]+", text):  # the short form is a context role (LTI 1.3 core, A.2.3)
        return text
    return None


def course_role(roles: Iterable[Any]) -> str:
    """'teacher', 'student' or 'observer' from the launch's (or an NRPS member's) roles."""
    best = OBSERVER
    for role in roles if isinstance(roles, (list, tuple)) else ():
        name = context_role(role)
        mapped = ("teacher" if name in TEACHER_ROLES else "student" if name in STUDENT_ROLES
                  else OBSERVER if name in OBSERVER_ROLES else None)
        if mapped and _RANK[mapped] > _RANK[best]:
            best = mapped
    return best


def global_role(course_role_: str) -> str:
    """The global role of a new account made for this course role (an observer is no teacher)."""
    return "teacher" if course_role_ == "teacher" else "student"


def _username(db: Session, platform: LtiPlatform, sub: str) -> str:
    base = re.sub(r"[^a-z0-9._-]+", "-", sub.lower()).strip("-._") or "user"
    name = f"lti{platform.id}-{base}"[:64]
    if accounts.username_problem(name) is None and accounts.find_user(db, name) is None:
        return name
    # a sub that does not fit (too long, or taken after cutting): a digest of it is unique enough
    return f"lti{platform.id}-{hashlib.sha256(sub.encode()).hexdigest()[:24]}"


def _clean_name(value: Any) -> str:
    text = str(value or "").strip()[:200]
    return "" if accounts.text_problem(text, "the name") else text


def _clean_email(value: Any) -> str:
    text = str(value or "").strip()
    return "" if accounts.email_problem(text) else text


def person(db: Session, platform: LtiPlatform, sub: str, name: Any, email: Any, role: str) -> User:
    """The vdlab account of this LMS user (made now on first sight, with a password hash no password
    matches: the LMS signs them in; an admin can still set one with `vdlab user set-password`)."""
    def linked() -> User | None:
        link = db.scalar(select(LtiUser).where(LtiUser.platform_id == platform.id, LtiUser.sub == sub))
        return None if link is None else db.get(User, link.user_id)

    def create() -> User:
        user = User(username=_username(db, platform, sub), name=_clean_name(name), email=_clean_email(email),
                    role=global_role(role), password_hash=unusable_password_hash(),
                    must_change_password=False)
        db.add(user)
        db.flush()
        db.add(LtiUser(platform_id=platform.id, sub=sub, user_id=user.id))
        db.flush()
        return user

    user = linked() or create_or_winner(db, create, linked)[0]
    if _clean_name(name):
        user.name = _clean_name(name)
    if _clean_email(email):
        user.email = _clean_email(email)
    return user


def context_course(db: Session, platform: LtiPlatform, deployment_id: str, context: dict[str, Any]) -> LtiContext:
    """The mapping of this LMS context to a vdlab course (course made now on first launch)."""
    context_id = str(context.get("id") or "")

    def mapped() -> LtiContext | None:
        return db.scalar(select(LtiContext).where(LtiContext.platform_id == platform.id,
                                                  LtiContext.context_id == context_id))

    def create() -> LtiContext:
        title = _clean_name(context.get("title") or context.get("label")) or f"LMS course {context_id}"
        code = re.sub(r"[^A-Za-z0-9._-]+", "-", str(context.get("label") or "")).strip("-._")[:64]
        if not code or not re.match(accounts.COURSE_CODE_PATTERN, code) or \
                db.scalar(select(Course.id).where(Course.code == code)) is not None:
            code = f"LTI{platform.id}-{hashlib.sha256(context_id.encode()).hexdigest()[:12]}"
        course = accounts.create_course(db, None, code, title)
        row = LtiContext(platform_id=platform.id, context_id=context_id, deployment_id=deployment_id,
                         course_id=course.id)
        db.add(row)
        db.flush()
        return row

    return mapped() or create_or_winner(db, create, mapped)[0]


def enrol(db: Session, course_id: int, user: User, role: str) -> bool:
    """Give the user this course role (the LMS decides); True when the membership is new."""
    row = accounts.membership(db, course_id, user.id)
    if row is None:
        def create() -> Membership:
            new = Membership(course_id=course_id, user_id=user.id, role=role)
            db.add(new)
            db.flush()
            return new

        row, created = create_or_winner(db, create, lambda: accounts.membership(db, course_id, user.id))
        if created:
            return True
    row.role = role  # the LMS decides, also over what a concurrent launch stored
    return False


def remember_mentees(db: Session, platform: LtiPlatform, course_id: int, user: User, role: str,
                     claim: Any) -> None:
    """Keep the students this observer mentors in the course, as the launch's ``role_scope_mentor``
    claim names them (LMS user ids, LTI 1.3 core section 5.4.4); the LMS is the truth at every launch,
    so the set is replaced, and cleared for anyone who is not (or no longer) an observer here. Ids
    that are not short strings are dropped; at most MAX_MENTEES are kept."""
    wanted: set[str] = set()
    if role == OBSERVER and isinstance(claim, list):
        for sub in claim:
            if isinstance(sub, str) and 0 < len(sub) <= 255 and len(wanted) < MAX_MENTEES:
                wanted.add(sub)
    rows = db.scalars(select(LtiMentee).where(LtiMentee.course_id == course_id, LtiMentee.observer_id == user.id,
                                              LtiMentee.platform_id == platform.id)).all()
    have = {r.mentee_sub: r for r in rows}
    for sub, row in have.items():
        if sub not in wanted:
            db.delete(row)
    for sub in sorted(wanted - set(have)):
        db.add(LtiMentee(course_id=course_id, observer_id=user.id, platform_id=platform.id, mentee_sub=sub))
    db.flush()


def mentees(db: Session, course_id: int, observer_id: int) -> tuple[list[User], int]:
    """(the observer's mentees who are students of the course, by name; how many more the LMS named
    who are not: they have not opened vdlab yet, or are no student here). Nobody else's progress."""
    named = db.scalar(select(func.count(LtiMentee.id)).where(LtiMentee.course_id == course_id,
                                                            LtiMentee.observer_id == observer_id)) or 0
    students = list(db.scalars(
        select(User).join(LtiUser, LtiUser.user_id == User.id)
        .join(LtiMentee, (LtiMentee.platform_id == LtiUser.platform_id) & (LtiMentee.mentee_sub == LtiUser.sub))
        .join(Membership, (Membership.user_id == User.id) & (Membership.course_id == course_id))
        .where(LtiMentee.course_id == course_id, LtiMentee.observer_id == observer_id,
               Membership.role == "student")
        .order_by(User.name, User.id)).unique())
    return students, named - len(students)
