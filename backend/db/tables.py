"""Database tables (SQLAlchemy 2). Simulation models live in ``models/``; these are rows."""

from __future__ import annotations

from datetime import datetime, timezone
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite keeps no zone of its own)."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            value = value.replace(tzinfo=timezone.utc)
        return value.astimezone(timezone.utc).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.replace(tzinfo=timezone.utc)


class Base(DeclarativeBase):
    type_annotation_map = {datetime: UTCDateTime, dict[str, Any]: JSON, list[Any]: JSON}


class User(Base):
    __tablename__ = "users"
    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    email: Mapped[str] = mapped_column(String(254), default="")
    role: Mapped[str] = mapped_column(String(16))  # admin | teacher | student (global)
    password_hash: Mapped[str] = mapped_column(String(255))
    must_change_password: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Token(Base):
    """A login: random secret given to the client once, stored here only as its SHA-256."""

    __tablename__ = "tokens"
    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    kind: Mapped[str] = mapped_column(String(16))  # bearer | cookie
    csrf_hash: Mapped[str | None] = mapped_column(String(64), nullable=True)  # cookie logins only
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime]
    revoked_at: Mapped[datetime | None] = mapped_column(nullable=True)
    user: Mapped[User] = relationship()


class LoginFailure(Base):
    """Failed logins, for rate limiting per account and per client address."""

    __tablename__ = "login_failures"
    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), index=True)
    client: Mapped[str] = mapped_column(String(64), index=True)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class ServerValue(Base):
    """A value the whole installation shares, generated once (the server secret: backend.secrets_store).

    In the database, not in a file on one machine, so every web process and worker reads the same one."""

    __tablename__ = "server_values"
    name: Mapped[str] = mapped_column(String(64), primary_key=True)
    value: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Course(Base):
    __tablename__ = "courses"
    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(64), unique=True)
    title: Mapped[str] = mapped_column(String(200))
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Membership(Base):
    __tablename__ = "memberships"
    __table_args__ = (UniqueConstraint("course_id", "user_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    role: Mapped[str] = mapped_column(String(16))  # teacher | student (in this course)
    user: Mapped[User] = relationship()


class Assignment(Base):
    __tablename__ = "assignments"
    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    lab_id: Mapped[str] = mapped_column(String(64))
    title: Mapped[str] = mapped_column(String(200))
    description: Mapped[str] = mapped_column(Text, default="")
    due_at: Mapped[datetime | None] = mapped_column(nullable=True)
    max_attempts: Mapped[int | None] = mapped_column(Integer, nullable=True)  # None = unlimited
    # {task_id: {"rtol": x, "atol": y}}
    tolerances: Mapped[dict[str, Any]] = mapped_column(default=dict)
    # {param: value} or {param: {"low", "high", "step"}}
    parameter_overrides: Mapped[dict[str, Any]] = mapped_column(default=dict)
    # what a wrong numeric answer's feedback says: "correct" (correct or not), "direction" (and too
    # high / too low), "distance" (and how far off, in %); see backend.grading.FEEDBACK_POLICIES
    feedback: Mapped[str] = mapped_column(String(16), default="direction", server_default="direction")
    # how attempts make a score: "best_attempt" (the best single submission) or "best_per_task"
    # (each task's best result over all submissions); see backend.grading.SCORING_POLICIES
    scoring: Mapped[str] = mapped_column(String(16), default="best_per_task", server_default="best_per_task")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ParameterSetRow(Base):
    """One student's parameters for one assignment, with the reference answers made from them."""

    __tablename__ = "parameter_sets"
    __table_args__ = (UniqueConstraint("assignment_id", "student_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    assignment_id: Mapped[int] = mapped_column(ForeignKey("assignments.id", ondelete="CASCADE"), index=True)
    student_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    roll: Mapped[int] = mapped_column(Integer, default=0)
    seed: Mapped[str] = mapped_column(String(64))
    source: Mapped[str] = mapped_column(String(16), default="generated")  # generated | manual | import
    values: Mapped[dict[str, Any]] = mapped_column()
    reference_answers: Mapped[dict[str, Any]] = mapped_column()
    model_version: Mapped[str] = mapped_column(String(32))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)


class Run(Base):
    __tablename__ = "runs"
    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    assignment_id: Mapped[int | None] = mapped_column(ForeignKey("assignments.id", ondelete="SET NULL"), nullable=True, index=True)
    lab_id: Mapped[str] = mapped_column(String(64))
    experiment_id: Mapped[str] = mapped_column(String(64))
    parameters: Mapped[dict[str, Any]] = mapped_column()
    inputs: Mapped[dict[str, Any]] = mapped_column()
    status: Mapped[str] = mapped_column(String(16), default="queued")  # queued | running | done | failed
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    model_version: Mapped[str] = mapped_column(String(32))
    cache_key: Mapped[str] = mapped_column(String(64), index=True)
    cached_from: Mapped[int | None] = mapped_column(Integer, nullable=True)
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # the result without arrays: dataset/series names and units, matrices' names, tables, messages
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)  # compressed arrays
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(nullable=True)
    wall_time_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    # Who executes it (backend.executors): "queue" for a job queue run, else the id of the service
    # instance whose embedded pool runs it (see ServiceInstance); NULL for runs older than this.
    runner: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    # How often a worker started it (incremented in the database as each execution begins): 1 for a
    # normal run, 2 after a retry; "no run executed twice" is this column.
    executions: Mapped[int] = mapped_column(Integer, default=0, server_default="0")


class ServiceInstance(Base):
    """A live process with an embedded run pool, beating every few seconds (backend.executors.embedded).

    At start a process fails only the active runs of instances whose heartbeat is stale or missing,
    never those of another live process."""

    __tablename__ = "service_instances"
    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    host: Mapped[str] = mapped_column(String(255), default="")
    pid: Mapped[int] = mapped_column(Integer, default=0)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    heartbeat_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class Submission(Base):
    __tablename__ = "submissions"
    id: Mapped[int] = mapped_column(primary_key=True)
    assignment_id: Mapped[int] = mapped_column(ForeignKey("assignments.id", ondelete="CASCADE"), index=True)
    student_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    parameter_set_id: Mapped[int] = mapped_column(ForeignKey("parameter_sets.id", ondelete="CASCADE"))
    attempt: Mapped[int] = mapped_column(Integer)
    # the parameter set's roll this was graded against: a re-roll keeps old submissions, marked by it
    roll: Mapped[int] = mapped_column(Integer, default=0)
    raw_answers: Mapped[dict[str, Any]] = mapped_column()
    parsed_answers: Mapped[dict[str, Any]] = mapped_column()
    results: Mapped[dict[str, Any]] = mapped_column()  # per task: correct, score, feedback, tolerance
    score: Mapped[float] = mapped_column(Float)  # 0..1, weighted over tasks
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ModelDocumentRow(Base):
    """A saved model document of an assignment: a student's own (slot ``student:<id>``), or the teacher's
    ``starting`` model students extend or ``reference`` model answers are graded against."""

    __tablename__ = "model_documents"
    __table_args__ = (UniqueConstraint("assignment_id", "slot"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    assignment_id: Mapped[int] = mapped_column(ForeignKey("assignments.id", ondelete="CASCADE"), index=True)
    slot: Mapped[str] = mapped_column(String(32))  # "student:<user id>" | "starting" | "reference"
    student_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), nullable=True)
    document: Mapped[dict[str, Any]] = mapped_column()
    updated_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)


class AuditEntry(Base):
    """Re-rolls, manual parameter changes, imports and overrides: who did what, when."""

    __tablename__ = "audit_log"
    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    actor_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    action: Mapped[str] = mapped_column(String(64))
    assignment_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    student_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    details: Mapped[dict[str, Any]] = mapped_column(default=dict)


# --------------------------------------------------------------------------------------------
# LTI 1.3 (backend/lti): platforms, the tool's keys, launch state, and what a launch maps to
# --------------------------------------------------------------------------------------------


class LtiPlatform(Base):
    """An LMS registered by an admin: its issuer and client id, its URLs, its deployment ids."""

    __tablename__ = "lti_platforms"
    __table_args__ = (UniqueConstraint("issuer", "client_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    issuer: Mapped[str] = mapped_column(String(500))
    client_id: Mapped[str] = mapped_column(String(200))
    auth_login_url: Mapped[str] = mapped_column(String(1000))
    auth_token_url: Mapped[str] = mapped_column(String(1000))
    auth_audience: Mapped[str | None] = mapped_column(String(1000), nullable=True)
    jwks_url: Mapped[str] = mapped_column(String(1000))
    deployment_ids: Mapped[list[Any]] = mapped_column(default=list)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class LtiToolKey(Base):
    """The tool's RSA key pair (signs deep-linking responses and service token requests)."""

    __tablename__ = "lti_tool_keys"
    id: Mapped[int] = mapped_column(primary_key=True)
    kid: Mapped[str] = mapped_column(String(64), unique=True)
    private_pem: Mapped[str] = mapped_column(Text)
    public_pem: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class LtiLaunchState(Base):
    """Short-lived OIDC state: nonces issued at login (deleted when used: a replay finds none) and
    validated launches kept for deep linking. In the database so any web process can finish a login."""

    __tablename__ = "lti_launch_state"
    key: Mapped[str] = mapped_column(String(255), primary_key=True)
    value: Mapped[dict[str, Any]] = mapped_column(JSON)
    expires_at: Mapped[datetime] = mapped_column(index=True)


class LtiUser(Base):
    __tablename__ = "lti_users"
    __table_args__ = (UniqueConstraint("platform_id", "sub"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    platform_id: Mapped[int] = mapped_column(ForeignKey("lti_platforms.id", ondelete="CASCADE"), index=True)
    sub: Mapped[str] = mapped_column(String(255))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)


class LtiMentee(Base):
    """A student an observer (LMS Mentor) mentors in a course, as the LMS named them at the observer's
    last launch (the ``role_scope_mentor`` claim: the mentees' LMS user ids). Kept by LMS id, not by
    account: a mentee who has not opened vdlab yet has no account, and is found once they have."""

    __tablename__ = "lti_mentees"
    __table_args__ = (UniqueConstraint("course_id", "observer_id", "platform_id", "mentee_sub"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    observer_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    platform_id: Mapped[int] = mapped_column(ForeignKey("lti_platforms.id", ondelete="CASCADE"))
    mentee_sub: Mapped[str] = mapped_column(String(255))


class LtiContext(Base):
    """An LMS course (context) mapped to a vdlab course, with the service URLs its launches carried."""

    __tablename__ = "lti_contexts"
    __table_args__ = (UniqueConstraint("platform_id", "context_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    platform_id: Mapped[int] = mapped_column(ForeignKey("lti_platforms.id", ondelete="CASCADE"), index=True)
    context_id: Mapped[str] = mapped_column(String(255))
    deployment_id: Mapped[str] = mapped_column(String(255))
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    memberships_url: Mapped[str | None] = mapped_column(String(1000), nullable=True)  # NRPS
    lineitems_url: Mapped[str | None] = mapped_column(String(1000), nullable=True)  # AGS
    ags_scopes: Mapped[list[Any]] = mapped_column(default=list)


class LtiResourceLink(Base):
    """An LMS link (placement) that opens one vdlab assignment; its AGS line item once known."""

    __tablename__ = "lti_resource_links"
    __table_args__ = (UniqueConstraint("context_id", "resource_link_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    context_id: Mapped[int] = mapped_column(ForeignKey("lti_contexts.id", ondelete="CASCADE"), index=True)
    resource_link_id: Mapped[str] = mapped_column(String(255))
    assignment_id: Mapped[int | None] = mapped_column(ForeignKey("assignments.id", ondelete="SET NULL"),
                                                      nullable=True, index=True)
    lineitem_url: Mapped[str | None] = mapped_column(String(1000), nullable=True)


class LtiScoreSend(Base):
    """One score passback (AGS) to send or sent: the teacher-visible log, and the retry queue."""

    __tablename__ = "lti_score_log"
    id: Mapped[int] = mapped_column(primary_key=True)
    resource_link_id: Mapped[int] = mapped_column(ForeignKey("lti_resource_links.id", ondelete="CASCADE"), index=True)
    assignment_id: Mapped[int] = mapped_column(ForeignKey("assignments.id", ondelete="CASCADE"), index=True)
    student_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    status: Mapped[str] = mapped_column(String(16), default="pending", index=True)  # pending | sent | failed
    tries: Mapped[int] = mapped_column(Integer, default=0)
    next_try_at: Mapped[datetime] = mapped_column(default=utcnow)
    score_given: Mapped[float | None] = mapped_column(Float, nullable=True)  # what was (last) sent, 0..1
    lineitem_url: Mapped[str | None] = mapped_column(String(1000), nullable=True)
    last_error: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    sent_at: Mapped[datetime | None] = mapped_column(nullable=True)
