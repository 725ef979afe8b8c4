"""Accounts, course membership, roster import and login rate limiting: plain logic, no HTTP.

Routers (``backend/api/auth.py``, ``users.py``, ``courses.py``), the CLI and the demo seeding all
call these functions, so a user made by ``vdlab user add`` and one made by ``POST /users`` are the
same thing. Errors are :class:`backend.errors.ApiError` (a status and a message a person can act
on), which the CLI prints and the API turns into the JSON error shape.
"""

from __future__ import annotations

import math
import re
import unicodedata
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from typing import Literal

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.config import Settings
from backend.csvfiles import read_rows
from backend.db.locks import lock_names
from backend.db.tables import Course, LoginFailure, Membership, User
from backend.errors import ApiError
from backend.security import hash_password, new_password

GLOBAL_ROLES = ("admin", "teacher", "student")
COURSE_ROLES = ("teacher", "student")
GlobalRole = Literal["admin", "teacher", "student"]
CourseRole = Literal["teacher", "student"]

# Usernames: 2-64 characters, letters, digits and . _ - (starting with a letter or digit).
# Stored and compared in lower case, so "Alice" and "alice" are one account.
USERNAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{1,63}$"
USERNAME_RULE = "2-64 characters: letters, digits, '.', '_' or '-', starting with a letter or digit"
_USERNAME_RE = re.compile(USERNAME_PATTERN)
_EMAIL_RE = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
PASSWORD_MIN = 8
PASSWORD_MAX = 256


def normalize_username(username: str) -> str:
    return username.strip().lower()


def username_problem(username: str) -> str | None:
    """Why this username is not acceptable, or None."""
    if not _USERNAME_RE.match(username):
        return f"invalid username {username!r}: {USERNAME_RULE}"
    return None


def email_problem(email: str) -> str | None:
    if email and (len(email) > 254 or not _EMAIL_RE.match(email)):
        return f"invalid email address {email!r}"
    return None


# Embedding, override and isolate controls reorder how text is shown ("Trojan Source"): a name or
# title with U+202E displays differently from what is stored and sorted.
_BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def text_problem(text: str, what: str, multiline: bool = False) -> str | None:
    """Why a name or title is not acceptable (NUL and other control characters, bidirectional
    overrides, lone surrogates; line breaks only where ``multiline``), or None."""
    for ch in text:
        if multiline and ch in "\t\n\r":
            continue
        category = unicodedata.category(ch)
        if ch in _BIDI_CONTROLS:
            return (f"{what} contains the bidirectional control character U+{ord(ch):04X}, which shows the text "
                    "in another order than it is stored; remove it")
        if category in ("Cc", "Cs") or (not multiline and category in ("Zl", "Zp")):
            return f"{what} contains the control character U+{ord(ch):04X}; remove it"
    return None


def password_problem(password: str) -> str | None:
    if len(password) < PASSWORD_MIN:
        return f"the password needs at least {PASSWORD_MIN} characters"
    if len(password) > PASSWORD_MAX:
        return f"the password may have at most {PASSWORD_MAX} characters"
    return None


def _invalid(field_name: str, message: str) -> ApiError:
    return ApiError(422, message, fields=[{"field": field_name, "message": message}])


# --------------------------------------------------------------------------------------------
# Users
# --------------------------------------------------------------------------------------------


def find_user(db: Session, username: str) -> User | None:
    return db.scalar(select(User).where(User.username == normalize_username(username)))


def create_user(
    db: Session,
    username: str,
    role: str,
    *,
    name: str = "",
    email: str = "",
    password: str | None = None,
    one_time: tuple[str, str] | None = None,
) -> tuple[User, str | None]:
    """Create an account. Returns (user, generated one-time password or None when one was given).

    A generated password is marked ``must_change_password``. Duplicate username -> 409. ``one_time``
    is a generated (password, hash) made beforehand by :func:`one_time_credentials`, so that the slow
    hash is not computed inside the caller's write transaction.
    """
    username = normalize_username(username)
    if problem := username_problem(username):
        raise _invalid("username", problem)
    if role not in GLOBAL_ROLES:
        raise _invalid("role", f"role must be one of {', '.join(GLOBAL_ROLES)}")
    name, email = (name or "").strip(), (email or "").strip()
    if len(name) > 200:
        raise _invalid("name", "the name may have at most 200 characters")
    if problem := text_problem(name, "the name"):
        raise _invalid("name", problem)
    if problem := email_problem(email):
        raise _invalid("email", problem)
    generated = password_hash = None
    if one_time is not None:
        generated, password_hash = one_time
    elif password is None:
        password = generated = new_password()
    elif problem := password_problem(password):
        raise _invalid("password", problem)
    if find_user(db, username) is not None:
        raise ApiError(409, f"the username {username!r} is taken", fields=[{"field": "username", "message": "taken"}])
    user = User(username=username, name=name, email=email, role=role,
                password_hash=password_hash or hash_password(password), must_change_password=generated is not None)
    db.add(user)
    db.flush()
    return user, generated


def one_time_credentials() -> tuple[str, str]:
    """A generated one-time password and its hash (Argon2: slow; compute it before a write transaction)."""
    password = new_password()
    return password, hash_password(password)


def set_password(db: Session, user: User, password: str) -> None:
    if problem := password_problem(password):
        raise _invalid("new_password", problem)
    user.password_hash = hash_password(password)
    user.must_change_password = False
    db.flush()


# --------------------------------------------------------------------------------------------
# Courses and members
# --------------------------------------------------------------------------------------------

COURSE_CODE_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"


def create_course(db: Session, creator: User | None, code: str, title: str) -> Course:
    """A new course; its creator (when given) becomes its teacher. Duplicate code -> 409."""
    code = code.strip()
    if not re.match(COURSE_CODE_PATTERN, code):
        raise _invalid("code", "a course code has 1-64 letters, digits, '.', '_' or '-'")
    if db.scalar(select(Course.id).where(Course.code == code)) is not None:
        raise ApiError(409, f"a course with the code {code!r} exists", fields=[{"field": "code", "message": "taken"}])
    if problem := text_problem(title, "the title"):
        raise _invalid("title", problem)
    course = Course(code=code, title=title.strip(), created_by=creator.id if creator else None)
    db.add(course)
    db.flush()
    if creator is not None:
        db.add(Membership(course_id=course.id, user_id=creator.id, role="teacher"))
        db.flush()
    return course


def membership(db: Session, course_id: int, user_id: int) -> Membership | None:
    return db.scalar(select(Membership).where(Membership.course_id == course_id, Membership.user_id == user_id))


def _teacher_count(db: Session, course_id: int) -> int:
    return db.scalar(select(func.count()).select_from(Membership)
                     .where(Membership.course_id == course_id, Membership.role == "teacher")) or 0


@dataclass
class AddResult:
    membership: Membership
    password: str | None = None  # the one-time password when the account was created now
    created_account: bool = False
    created_membership: bool = False


def add_member(
    db: Session,
    actor: User | None,
    course: Course,
    username: str,
    role: str,
    *,
    name: str = "",
    email: str = "",
    one_time: tuple[str, str] | None = None,
) -> AddResult:
    """Enrol ``username`` in ``course`` with ``role``, creating a student account if it is new
    (with ``one_time`` credentials when the caller made them beforehand).

    - A new account gets the global role of its course role and a one-time password. Only an admin
      (or ``actor=None``: the CLI) may create a new *teacher* account this way; a teacher adds
      existing accounts as co-teachers.
    - An existing account keeps its name and email (a teacher does not edit other people's accounts).
    - An existing member gets the requested role; demoting the course's last teacher is a 409.
    """
    if role not in COURSE_ROLES:
        raise _invalid("role", f"role must be one of {', '.join(COURSE_ROLES)}")
    user = find_user(db, username)
    password = None
    created_account = False
    if user is None:
        if role == "teacher" and actor is not None and actor.role != "admin":
            raise ApiError(403, f"there is no account {normalize_username(username)!r}; only an admin can create "
                                "teacher accounts (add an existing account as a co-teacher)")
        user, password = create_user(db, username, role, name=name, email=email, one_time=one_time)
        created_account = True
    row = membership(db, course.id, user.id)
    if row is None:
        row = Membership(course_id=course.id, user_id=user.id, role=role)
        db.add(row)
        db.flush()
        return AddResult(row, password, created_account, True)
    if row.role != role:
        if row.role == "teacher" and _teacher_count(db, course.id) <= 1:
            raise ApiError(409, f"{user.username} is the only teacher of {course.code}; add another teacher first")
        row.role = role
        db.flush()
    return AddResult(row, None, False, False)


def remove_member(db: Session, course: Course, user_id: int) -> None:
    row = membership(db, course.id, user_id)
    if row is None:
        raise ApiError(404, f"user {user_id} is not a member of {course.code}")
    if row.role == "teacher" and _teacher_count(db, course.id) <= 1:
        raise ApiError(409, f"user {user_id} is the only teacher of {course.code}; add another teacher first")
    db.delete(row)
    db.flush()


# --------------------------------------------------------------------------------------------
# Roster CSV import
# --------------------------------------------------------------------------------------------

ROSTER_COLUMNS = ("username", "name", "email")


@dataclass
class RosterReport:
    created: list[dict] = field(default_factory=list)  # [{"line", "username", "name", "password"}]
    added: list[dict] = field(default_factory=list)  # [{"line", "username", "name", "already_member"}]
    errors: list[dict] = field(default_factory=list)  # [{"line", "message"}]


def decode_csv(data: bytes) -> str:
    """Text of an uploaded file: UTF-8 (with or without a BOM, as Excel writes it), else Windows-1252."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")


def import_roster(db: Session, course: Course, data: bytes | str) -> RosterReport:
    """Enrol every valid line of a ``username,name,email`` CSV as a course student.

    Policy: the file is checked as a whole first. A file that cannot be read as a roster (no
    header, no ``username`` column, unknown columns) is a 422 and nothing is written. Otherwise
    every valid line is applied (new accounts get one-time passwords, existing accounts are just
    enrolled) and every invalid line is reported with its line number and not applied. Lines are
    checked before anything is written, so a line is either applied whole or not at all.
    Existing accounts keep their name and email; existing members keep their role.
    """
    text = decode_csv(data) if isinstance(data, bytes) else data
    if not text.strip():
        raise _invalid("file", "the file is empty; the first line must be the header username,name,email")
    numbered = [(n, cells) for n, cells in read_rows(text) if any(c.strip() for c in cells)]
    if not numbered:
        raise _invalid("file", "the file is empty; the first line must be the header username,name,email")
    rows = [cells for _n, cells in numbered]
    header = [h.strip().lower() for h in rows[0]]
    if "username" not in header:
        raise _invalid("file", f"the first line must be the header username,name,email (got {','.join(rows[0])!r})")
    unknown = [h for h in header if h not in ROSTER_COLUMNS]
    if unknown or len(set(header)) != len(header):
        raise _invalid("file", f"unknown or repeated columns {unknown or header}; the header is username,name,email")
    col = {h: i for i, h in enumerate(header)}

    report = RosterReport()
    seen: dict[str, int] = {}
    plan: list[tuple[int, str, str, str]] = []
    for line_no, cells in numbered[1:]:
        if len(cells) > len(header):
            report.errors.append({"line": line_no, "message": f"{len(cells)} values for {len(header)} columns"})
            continue
        cell = lambda key: cells[col[key]].strip() if key in col and col[key] < len(cells) else ""  # noqa: E731
        username, name, email = normalize_username(cell("username")), cell("name"), cell("email")
        problem = username_problem(username) if username else "the username is empty"
        problem = problem or email_problem(email) or ("the name is over 200 characters" if len(name) > 200 else None)
        problem = problem or text_problem(name, "the name")
        if problem is None and username in seen:
            problem = f"{username} is already on line {seen[username]}"
        if problem:
            report.errors.append({"line": line_no, "message": problem})
            continue
        seen[username] = line_no
        plan.append((line_no, username, name, email))

    # The new accounts' one-time passwords are hashed before the first write: Argon2 takes ~0.4 s a
    # hash, and on SQLite the write lock is held from a transaction's first INSERT to its commit
    # (backend.db.session), so hashing between inserts would hold everyone's writes for the roster.
    fresh = {username: one_time_credentials() for _n, username, _na, _e in plan if find_user(db, username) is None}
    for line_no, username, name, email in plan:
        result = add_member_keep_role(db, course, username, name=name, email=email, one_time=fresh.get(username))
        user = result.membership.user if result.membership.user is not None else db.get(User, result.membership.user_id)
        if result.created_account:
            report.created.append({"line": line_no, "username": username, "name": user.name, "password": result.password})
        else:
            report.added.append({"line": line_no, "username": username, "name": user.name,
                                 "already_member": not result.created_membership, "role": result.membership.role})
    return report


def add_member_keep_role(db: Session, course: Course, username: str, *, name: str = "", email: str = "",
                         one_time: tuple[str, str] | None = None) -> AddResult:
    """Enrol as a student unless already a member (then nothing changes)."""
    user = find_user(db, username)
    if user is not None:
        row = membership(db, course.id, user.id)
        if row is not None:
            return AddResult(row)
    return add_member(db, None, course, username, "student", name=name, email=email, one_time=one_time)


# --------------------------------------------------------------------------------------------
# Login rate limiting
# --------------------------------------------------------------------------------------------


def _now() -> datetime:
    return datetime.now(timezone.utc)


def _retry_at(db: Session, column, value: str, since: datetime, limit: int, window_s: float,
              excluding: int | None = None) -> datetime | None:
    """When the failures of this account / client fall below ``limit`` again (None: not limited)."""
    query = select(LoginFailure.at).where(column == value, LoginFailure.at > since)
    if excluding is not None:
        query = query.where(LoginFailure.id != excluding)
    times = db.scalars(query.order_by(LoginFailure.at)).all()
    if len(times) < limit:
        return None
    # The block lifts when enough of the oldest failures have left the window.
    return times[len(times) - limit] + timedelta(seconds=window_s)


def check_login_allowed(db: Session, username: str, client: str, settings: Settings,
                        excluding: int | None = None) -> None:
    """429 with Retry-After when this account or this client address has too many recent failures.

    Checked before the password is verified, so a blocked guesser learns nothing, not even from a
    right password. ``excluding``: the caller's own attempt (see :func:`begin_login_attempt`).
    """
    now = _now()
    since = now - timedelta(seconds=settings.login_window_s)
    username = normalize_username(username)[:64]
    window = settings.login_window_s
    # per account at login_max_failures; per address only at the much higher login_client_max_failures
    # (a class behind one NAT address must not be locked out by one student's typos)
    client_limit = settings.login_client_max_failures
    account_at = _retry_at(db, LoginFailure.username, username, since, settings.login_max_failures, window, excluding)
    client_at = _retry_at(db, LoginFailure.client, client[:64], since, client_limit, window, excluding)
    retry_at = max((t for t in (account_at, client_at) if t is not None), default=None)
    if retry_at is None:
        return
    seconds = max(1, math.ceil((retry_at - now).total_seconds()))
    what = "for this account" if account_at is not None else "from your address"
    if account_at is not None and client_at is not None:
        what = "for this account and from your address"
    # one sentence with the wait in seconds: a clock time would be in the server's zone, not the reader's
    raise ApiError(429, f"too many failed sign-ins {what}; try again in {seconds} s",
                   headers={"Retry-After": str(seconds)})


def begin_login_attempt(db: Session, username: str, client: str, settings: Settings) -> int:
    """Count a sign-in attempt before its password is verified: a 429 over a limit, else its id.

    The attempt is stored (and committed) as a failure at once; a right password removes it
    (:func:`clear_login_failures`, :func:`forget_login_attempt`), a wrong one leaves it. Counting first and
    storing after the Argon2 verification (a fraction of a second) let every attempt that arrived within
    that time pass the check: 50 guesses sent at once were all verified against a limit of 5. Now the
    check and the store are one step, one transaction at a time per account and client: PostgreSQL by
    named locks (``backend.db.locks``), SQLite by its single writer, taken by the INSERT before the count.
    """
    now = _now()
    username, client = normalize_username(username)[:64], client[:64]
    lock_names(db, f"login-account:{username}", f"login-client:{client}")
    attempt = LoginFailure(username=username, client=client, at=now)
    db.add(attempt)
    db.flush()
    try:
        check_login_allowed(db, username, client, settings, excluding=attempt.id)
    except ApiError:
        db.rollback()  # a refused attempt is not counted (nor verified)
        raise
    # Old rows are no use to anyone: drop them while we are here (the `at` column is indexed).
    db.execute(delete(LoginFailure).where(LoginFailure.at <= now - timedelta(seconds=settings.login_window_s)))
    db.commit()  # counted even though the request may end in an error; the locks end here
    return attempt.id


def forget_login_attempt(db: Session, attempt_id: int) -> None:
    """The attempt was a right password: it is not a failure."""
    db.execute(delete(LoginFailure).where(LoginFailure.id == attempt_id))


def clear_login_failures(db: Session, username: str, client: str) -> None:
    """After a good login: forget this account's failures *from this client* only.

    Failures of other accounts from this client stay (a guesser cannot reset the per-client count
    by signing in to an account of their own), and failures from other clients stay (the real
    owner signing in does not reset a distributed guesser's per-client count).
    """
    db.execute(delete(LoginFailure).where(LoginFailure.username == normalize_username(username)[:64],
                                          LoginFailure.client == client[:64]))
