"""LTI Advantage services: deep-linking response, NRPS roster sync, AGS score passback.

Score passback (AGS) after each graded submission: the submission route calls
:func:`after_graded_submission`, which only queues a row in ``lti_score_log`` (same transaction:
no submission without its queued score, and no network call inside the request). After the commit a
sender thread delivers what is due (:func:`deliver_due`): the score under the assignment's scoring
policy, computed from the stored submissions when it is sent (a retry sends the latest score, not
a stale one), as ``scoreGiven`` of 100. An LMS that does not answer, or answers with an error, is
tried again after RETRY_DELAYS_S; after the last try the row is ``failed`` (the teacher sees the
log and can send again). ``vdlab lti send-scores`` delivers what is due from the command line.
"""

from __future__ import annotations

import html
import logging
import re
import threading
from datetime import datetime, timedelta, timezone
from typing import Any

import requests
from pylti1p3.assignments_grades import AssignmentsGradesService
from pylti1p3.deep_link_resource import DeepLinkResource
from pylti1p3.exception import LtiException
from pylti1p3.grade import Grade
from pylti1p3.lineitem import LineItem
from pylti1p3.names_roles import NamesRolesProvisioningService
from pylti1p3.service_connector import ServiceConnector
from sqlalchemy import event, func, select
from sqlalchemy.orm import Session

import labs
from backend import grading
from backend.db.tables import (Assignment, LtiContext, LtiPlatform, LtiResourceLink, LtiScoreSend, LtiUser,
                               Submission, User)
from backend.errors import ApiError
from backend.lti import identity
from backend.lti.adapter import http_session, registration_of
from backend.lti.launch import AGS_CLAIM, redirect_target_problem, restore
from labs.base import LabError

log = logging.getLogger("vdlab.lti")

SCORE_MAXIMUM = 100.0
RETRY_DELAYS_S = (10, 60, 300, 1800, 7200)  # then failed: 6 tries over about 2.5 hours
LINEITEM_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/lineitem"
SCORE_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/score"


def _now() -> datetime:
    return datetime.now(timezone.utc)


class ExactLinkConnector(ServiceConnector):
    """pylti1p3's connector with the next-page link used exactly as the platform sent it: pylti1p3
    lowercases the whole Link header before reading it, so an opaque cursor in mixed case (Moodle's
    paths, Canvas's page tokens) became another URL (a 400/404 from the platform: the roster sync's 502).
    Link relations are case-insensitive (RFC 8288), the URL is not."""

    _NEXT = re.compile(r'<([^>]*)>\s*;[^,]*?\brel\s*=\s*"?next"?', re.IGNORECASE)
    MAX_PAGES = 1000  # pylti1p3 follows next links without end: an LMS that always sends one would hang us

    def make_service_request(self, *args: Any, **kwargs: Any):  # type: ignore[override]
        self._pages = getattr(self, "_pages", 0) + 1
        if self._pages > self.MAX_PAGES:
            raise ValueError(f"the LMS sent more than {self.MAX_PAGES} pages (a next link that never ends?)")
        out = super().make_service_request(*args, **kwargs)
        link = next((v for k, v in out["headers"].items() if k.lower() == "link"), "")
        match = self._NEXT.search(str(link).replace("\n", " "))
        out["next_page_url"] = match.group(1).strip() if match else None
        return out


def _connector(db: Session, platform: LtiPlatform, http) -> ServiceConnector:
    return ExactLinkConnector(registration_of(db, platform), http)


# --------------------------------------------------------------------------------------------
# deep linking
# --------------------------------------------------------------------------------------------


def deep_link_response(db: Session, launch_id: str, assignment: Assignment, launch_url: str, http) -> dict[str, str]:
    """The signed LtiDeepLinkingResponse for one assignment, and the form that posts it to the LMS."""
    launch = restore(db, launch_id, http)
    data = launch.get_launch_data()
    resource = DeepLinkResource().set_url(launch_url).set_title(assignment.title) \
        .set_custom_params({"assignment_id": str(assignment.id)})
    scopes = (data.get(AGS_CLAIM) or {}).get("scope") or []
    if LINEITEM_SCOPE in scopes:  # the LMS makes the grade column with the link
        resource.set_lineitem(LineItem().set_score_maximum(SCORE_MAXIMUM).set_label(assignment.title)
                              .set_resource_id(f"vdlab-assignment-{assignment.id}"))
    deep_link = launch.get_deep_link()
    jwt_value = deep_link.get_response_jwt([resource])
    return_url = data["https://purl.imsglobal.org/spec/lti-dl/claim/deep_linking_settings"]["deep_link_return_url"]
    if (problem := redirect_target_problem(return_url)) is not None:  # checked at the launch too
        raise ApiError(409, f"the LMS's deep_link_return_url {problem}: nothing to send the content to")
    # pylti1p3's get_response_form_html does not escape the return URL; this does
    form = (f'<form id="lti-deep-link" action="{html.escape(return_url)}" method="POST">'
            f'<input type="hidden" name="JWT" value="{html.escape(jwt_value)}"></form>'
            "<script>document.getElementById('lti-deep-link').submit();</script>")
    return {"return_url": return_url, "jwt": jwt_value, "form_html": form}


# --------------------------------------------------------------------------------------------
# roster (NRPS)
# --------------------------------------------------------------------------------------------


def sync_roster(db: Session, course_id: int, http) -> dict[str, int]:
    """Pull the members of every LMS context mapped to this course; make accounts and memberships.

    Members the LMS reports as inactive are counted and left as they are (vdlab removes nobody:
    a teacher does that, keeping the student's submissions).

    Nothing slow runs in a transaction: the LMS is asked with none open (the transaction that read the
    course is committed first); then every account and membership is written in one transaction, the
    caller's: all of the roster or none. New accounts get a password hash no password matches
    (``security.unusable_password_hash``: no Argon2 here at all)."""
    contexts = [c for c in db.scalars(select(LtiContext).where(LtiContext.course_id == course_id))
                if c.memberships_url]
    if not contexts:
        raise ApiError(409, "this course has no LMS roster service: launch vdlab from the LMS course first "
                            "(the launch tells vdlab where the roster is)", code="no_lti_roster")
    sources = [(db.get(LtiPlatform, ctx.platform_id), ctx.memberships_url) for ctx in contexts]
    connectors = [_connector(db, platform, http) for platform, _url in sources]
    db.commit()
    rosters = []
    for (platform, url), connector in zip(sources, connectors):
        nrps = NamesRolesProvisioningService(connector, {"context_memberships_url": url})
        try:
            rosters.append((platform, nrps.get_members()))
        except (LtiException, requests.RequestException, ValueError) as exc:
            raise ApiError(502, f"the LMS roster service did not answer usefully: {exc}", code="lti_service") from None
    out = {"members": 0, "new_accounts": 0, "new_memberships": 0, "inactive": 0}
    for platform, members in rosters:
        for m in members:
            out["members"] += 1
            if str(m.get("status", "Active")) != "Active":
                out["inactive"] += 1
                continue
            sub = str(m.get("user_id") or "")
            if not sub:
                continue
            known = db.scalar(select(LtiUser.id).where(LtiUser.platform_id == platform.id, LtiUser.sub == sub))
            role = identity.course_role(m.get("roles") or [])
            user = identity.person(db, platform, sub, m.get("name"), m.get("email"), role)
            out["new_accounts"] += known is None
            out["new_memberships"] += identity.enrol(db, course_id, user, role)
    db.flush()
    return out


# --------------------------------------------------------------------------------------------
# scores (AGS)
# --------------------------------------------------------------------------------------------


def after_graded_submission(request: Any, db: Session, assignment: Assignment, student: User) -> None:
    """Queue the student's score for every LMS link to this assignment (nothing when there is none)."""
    links = list(db.scalars(select(LtiResourceLink).where(LtiResourceLink.assignment_id == assignment.id)))
    if not links:
        return
    queued = False
    for link in links:
        ctx = db.get(LtiContext, link.context_id)
        if SCORE_SCOPE not in (ctx.ags_scopes or []):
            continue
        if db.scalar(select(LtiUser.id).where(LtiUser.platform_id == ctx.platform_id,
                                              LtiUser.user_id == student.id)) is None:
            continue  # not someone the LMS knows
        row = db.scalar(select(LtiScoreSend).where(LtiScoreSend.resource_link_id == link.id,
                                                   LtiScoreSend.student_id == student.id,
                                                   LtiScoreSend.status == "pending"))
        if row is None:
            db.add(LtiScoreSend(resource_link_id=link.id, assignment_id=assignment.id, student_id=student.id,
                                status="pending", next_try_at=_now()))
        else:
            row.next_try_at = _now()  # the newer score goes at once
        queued = True
    if queued and getattr(request.app.state, "lti_send_in_background", True):
        state, sessionmaker = request.app.state, request.app.state.sessionmaker
        event.listen(db, "after_commit", lambda _s: start_sender(state, sessionmaker), once=True)


def _score_of(db: Session, assignment: Assignment, student_id: int) -> float | None:
    try:
        lab = labs.get_lab(assignment.lab_id)
    except LabError:
        lab = None
    subs = list(db.scalars(select(Submission).where(Submission.assignment_id == assignment.id,
                                                    Submission.student_id == student_id).order_by(Submission.id)))
    return grading.credited(lab, subs, assignment.scoring or grading.DEFAULT_SCORING)["score"]


def _send_one(db: Session, row: LtiScoreSend, http) -> None:
    link = db.get(LtiResourceLink, row.resource_link_id)
    ctx = db.get(LtiContext, link.context_id)
    platform = db.get(LtiPlatform, ctx.platform_id)
    assignment = db.get(Assignment, row.assignment_id)
    sub = db.scalar(select(LtiUser.sub).where(LtiUser.platform_id == platform.id, LtiUser.user_id == row.student_id))
    score = _score_of(db, assignment, row.student_id) or 0.0
    ags = AssignmentsGradesService(_connector(db, platform, http),
                                   {"scope": list(ctx.ags_scopes or []), "lineitems": ctx.lineitems_url,
                                    "lineitem": link.lineitem_url})
    lineitem = None
    if not link.lineitem_url:
        lineitem = ags.find_or_create_lineitem(
            LineItem().set_tag(f"vdlab-assignment-{assignment.id}").set_label(assignment.title)
            .set_score_maximum(SCORE_MAXIMUM).set_resource_id(f"vdlab-assignment-{assignment.id}")
            .set_resource_link_id(link.resource_link_id))
        link.lineitem_url = lineitem.get_id()
    grade = Grade().set_score_given(round(score * SCORE_MAXIMUM, 4)).set_score_maximum(SCORE_MAXIMUM) \
        .set_timestamp(_now().isoformat()).set_activity_progress("Submitted") \
        .set_grading_progress("FullyGraded").set_user_id(sub)
    ags.put_grade(grade, lineitem)
    row.score_given, row.lineitem_url = score, link.lineitem_url


def deliver_due(db: Session, http, now: datetime | None = None) -> dict[str, int]:
    """Send every pending score whose time has come; the caller commits. Returns counts."""
    now = now or _now()
    out = {"sent": 0, "retry": 0, "failed": 0}
    # FOR UPDATE SKIP LOCKED on PostgreSQL: two web processes' senders never take the same row
    # (SQLite has one writer at a time anyway; SQLAlchemy leaves the clause out there)
    rows = list(db.scalars(select(LtiScoreSend).where(LtiScoreSend.status == "pending",
                                                      LtiScoreSend.next_try_at <= now).order_by(LtiScoreSend.id)
                           .with_for_update(skip_locked=True)))
    for row in rows:
        row.tries += 1
        try:
            _send_one(db, row, http)
        except (LtiException, requests.RequestException, ValueError, KeyError, AssertionError) as exc:
            row.last_error = str(exc)[:2000]
            if row.tries > len(RETRY_DELAYS_S):
                row.status = "failed"
                out["failed"] += 1
            else:
                row.next_try_at = now + timedelta(seconds=RETRY_DELAYS_S[row.tries - 1])
                out["retry"] += 1
            log.warning("LTI score passback %s (try %s) failed: %s", row.id, row.tries, row.last_error)
        else:
            row.status, row.sent_at, row.last_error = "sent", now, None
            out["sent"] += 1
        db.flush()
    return out


def next_due(db: Session) -> datetime | None:
    return db.scalar(select(LtiScoreSend.next_try_at).where(LtiScoreSend.status == "pending")
                     .order_by(LtiScoreSend.next_try_at).limit(1))


_sender_lock = threading.Lock()


def resume_pending(state: Any, sessionmaker) -> bool:
    """At a process's start: deliver what another process left pending (True when there is some).

    The retry schedule lives in the sender thread of the process that queued a score (it sleeps
    until the next try is due); when that process stops, nobody else knew. The rows are in the
    database, so any process that starts (a restart, or another web process) picks them up."""
    with sessionmaker() as db:
        pending = db.scalar(select(LtiScoreSend.id).where(LtiScoreSend.status == "pending").limit(1))
    if pending is None:
        return False
    start_sender(state, sessionmaker)
    return True


def start_sender(state: Any, sessionmaker) -> None:
    """One sender thread per app: delivers what is due, sleeps until the next retry, ends when nothing is left."""
    with _sender_lock:
        running = getattr(state, "lti_sender", None)
        if running is not None and running.is_alive():
            state.lti_sender_wake.set()
            return
        state.lti_sender_wake = threading.Event()
        thread = threading.Thread(target=_sender_loop, args=(state, sessionmaker), name="vdlab-lti-sender", daemon=True)
        state.lti_sender = thread
        thread.start()


def _sender_loop(state: Any, sessionmaker) -> None:
    http = http_session(state)
    while True:
        state.lti_sender_wake.clear()
        try:
            with sessionmaker() as db:
                deliver_due(db, http)
                db.commit()
                due = next_due(db)
        except Exception:  # noqa: BLE001 - the thread must not die silently with scores queued
            log.exception("LTI score sender")
            due = _now() + timedelta(seconds=RETRY_DELAYS_S[0])
        if due is None:
            with _sender_lock:
                if not state.lti_sender_wake.is_set():
                    state.lti_sender = None
                    return
            continue
        state.lti_sender_wake.wait(max(0.0, (due - _now()).total_seconds()))


def score_log(db: Session, assignment_id: int, limit: int, offset: int) -> tuple[int, list[dict[str, Any]]]:
    q = select(LtiScoreSend, User).join(User, User.id == LtiScoreSend.student_id) \
        .where(LtiScoreSend.assignment_id == assignment_id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = db.execute(q.order_by(LtiScoreSend.id.desc()).limit(limit).offset(offset)).tuples()
    return total, [{"id": r.id, "student": {"id": u.id, "username": u.username, "name": u.name}, "status": r.status,
                    "tries": r.tries, "score": r.score_given, "lineitem_url": r.lineitem_url,
                    "last_error": r.last_error, "created_at": r.created_at, "sent_at": r.sent_at,
                    "next_try_at": r.next_try_at if r.status == "pending" else None} for r, u in rows]


def resend(db: Session, assignment_id: int) -> int:
    """Failed sends of this assignment go back to the queue, due now. Returns how many."""
    rows = list(db.scalars(select(LtiScoreSend).where(LtiScoreSend.assignment_id == assignment_id,
                                                      LtiScoreSend.status == "failed")))
    for r in rows:
        r.status, r.tries, r.next_try_at = "pending", 0, _now()
    return len(rows)
