"""``vdlab demo``: seed a demo course, idempotently.

The demo course ``VD101`` gets one teacher (``teacher``), three students (``student1..3``) and one
assignment of every lab in ``labs.registry()``. Running it again adds only what is missing (a lab
added since, a member removed) and prints the same accounts.

Demo passwords are derived from the server secret, ``HMAC(secret, "vdlab-demo-password:" + username)``,
so a re-run prints the same passwords without storing them anywhere. A re-run prints a password
only while the account still has it (verified against the stored hash): an account that existed
before the demo, or whose password was changed since, is shown without one.
"""

from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass, field

from sqlalchemy import select
from sqlalchemy.orm import Session

import labs
from labs import driveline_builder
from backend import accounts
from backend.db.tables import Assignment, Course, Membership, ModelDocumentRow
from backend.security import verify_password

COURSE_CODE = "VD101"
COURSE_TITLE = "Vehicle dynamics (demo)"
TEACHER = ("teacher", "Terese Teacher", "teacher@example.org")
STUDENTS = [
    ("student1", "Stina Student", "student1@example.org"),
    ("student2", "Sven Student", "student2@example.org"),
    ("student3", "Sara Student", "student3@example.org"),
]
_ALPHABET = "abcdefghjkmnpqrstuvwxyz23456789"


def demo_password(secret: str, username: str) -> str:
    """The demo password of ``username``: 4 groups of 4 characters, from HMAC(secret, username)."""
    digest = hmac.new(secret.encode(), f"vdlab-demo-password:{username}".encode(), hashlib.sha256).digest()
    chars = [_ALPHABET[b % len(_ALPHABET)] for b in digest[:16]]
    return "-".join("".join(chars[i:i + 4]) for i in range(0, 16, 4))


@dataclass
class DemoAccount:
    role: str
    username: str
    password: str | None  # None: the account's password was not set by the demo (or was changed)
    created: bool


@dataclass
class DemoReport:
    course: Course
    course_created: bool
    accounts: list[DemoAccount] = field(default_factory=list)
    assignments: list[tuple[Assignment, bool]] = field(default_factory=list)  # (row, created now)


def _account(db: Session, secret: str, role: str, username: str, name: str, email: str) -> tuple[DemoAccount, int]:
    password = demo_password(secret, username)
    user = accounts.find_user(db, username)
    if user is None:
        user, _ = accounts.create_user(db, username, role, name=name, email=email, password=password)
        return DemoAccount(role, username, password, True), user.id
    shown = password if verify_password(password, user.password_hash) else None
    return DemoAccount(role, username, shown, False), user.id


def create_demo_assignment(db: Session, course: Course, lab) -> Assignment:
    """One assignment of ``lab`` with the lab's own ranges (no overrides, no due date, no limit)."""
    row = Assignment(course_id=course.id, lab_id=lab.id, title=lab.title, description=lab.summary,
                     tolerances={}, parameter_overrides={})
    db.add(row)
    db.flush()
    if lab.id in driveline_builder.LAB.assignments_of:  # students extend the two-inertia baseline there
        db.add(ModelDocumentRow(assignment_id=row.id, slot="starting", document=driveline_builder.baseline_document()))
        db.flush()
    return row


def seed_demo(db: Session, secret: str) -> DemoReport:
    """Create what is missing of the demo course; flushes, the caller commits."""
    course = db.scalar(select(Course).where(Course.code == COURSE_CODE))
    created = course is None
    if course is None:
        course = accounts.create_course(db, None, COURSE_CODE, COURSE_TITLE)
    report = DemoReport(course, created)
    for role, (username, name, email) in [("teacher", TEACHER)] + [("student", s) for s in STUDENTS]:
        account, user_id = _account(db, secret, role, username, name, email)
        report.accounts.append(account)
        if accounts.membership(db, course.id, user_id) is None:
            db.add(Membership(course_id=course.id, user_id=user_id, role=role))
            db.flush()
    existing = {a.lab_id: a for a in db.scalars(select(Assignment).where(Assignment.course_id == course.id))}
    for lab_id, lab in labs.registry().items():
        if lab_id in existing:
            report.assignments.append((existing[lab_id], False))
        else:
            report.assignments.append((create_demo_assignment(db, course, lab), True))
    return report

