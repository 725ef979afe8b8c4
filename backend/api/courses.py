"""Routes: courses and their rosters.

Every course route answers 404 to a non-member (no existence leak) and 403 to a member whose
course role is not enough (a student asking for the roster). A teacher of course A has no rights
in course B. Admins can do everything.
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from fastapi import APIRouter, Response
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select

from backend import accounts
from backend.api.users import UserOut
from backend.db.tables import Course, Membership, User
from backend.api.uploads import CsvUpload, csv_request_body
from backend.deps import DB, CurrentUser, IdPath, get_course_for, require_global_role
from backend.errors import ERRORS

router = APIRouter(tags=["courses"])


class CourseCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    code: str = Field(min_length=1, max_length=64, pattern=accounts.COURSE_CODE_PATTERN, examples=["VD101"])
    title: str = Field(min_length=1, max_length=200, examples=["Vehicle dynamics"])


class CourseOut(BaseModel):
    id: int
    code: str
    title: str
    created_at: datetime
    my_role: Literal["admin", "teacher", "student", "observer"] = Field(
        description="my role in this course; 'admin' for an admin who is not a member; 'observer' (an LMS "
                    "Mentor) sees the assignments and cannot submit")


class MemberAdd(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=2, max_length=64, pattern=accounts.USERNAME_PATTERN,
                          description=accounts.USERNAME_RULE)
    name: str = Field(default="", max_length=200, description="for a new account only")
    email: str = Field(default="", max_length=254, description="for a new account only")
    role: Literal["teacher", "student"] = "student"


class MemberOut(BaseModel):
    user: UserOut
    role: Literal["teacher", "student", "observer"]  # observer: only from an LMS (Mentor), read-only


class MemberAdded(MemberOut):
    password: str | None = Field(default=None, description="one-time password of a new account, shown only this once")


class RosterCreated(BaseModel):
    line: int
    username: str
    name: str
    password: str = Field(description="one-time password, shown only this once")


class RosterAdded(BaseModel):
    line: int
    username: str
    name: str
    already_member: bool = Field(description="true when the account was already in the course (nothing changed)")
    role: Literal["teacher", "student", "observer"]


class RosterError(BaseModel):
    line: int
    message: str


class RosterReport(BaseModel):
    """Valid lines are applied; invalid lines are listed in ``errors`` and not applied."""

    created: list[RosterCreated]
    added: list[RosterAdded]
    errors: list[RosterError]


def _course_out(db, user: User, course: Course) -> CourseOut:
    role = db.scalar(select(Membership.role).where(Membership.course_id == course.id, Membership.user_id == user.id))
    return CourseOut(id=course.id, code=course.code, title=course.title, created_at=course.created_at,
                     my_role=role or "admin")


@router.post("/courses", response_model=CourseOut, status_code=201, responses={**ERRORS},
             summary="Create a course (teacher, admin); the creator becomes its teacher")
def create_course(body: CourseCreate, user: CurrentUser, db: DB) -> CourseOut:
    require_global_role(user, "teacher", "admin")
    course = accounts.create_course(db, user, body.code, body.title)
    return CourseOut(id=course.id, code=course.code, title=course.title, created_at=course.created_at,
                     my_role="teacher")


@router.get("/courses", response_model=list[CourseOut], responses={**ERRORS},
            summary="The courses I am a member of (admin: all), each with my_role")
def list_courses(user: CurrentUser, db: DB) -> list[CourseOut]:
    if user.role == "admin":
        mine = dict(db.execute(select(Membership.course_id, Membership.role).where(Membership.user_id == user.id)).all())
        courses = db.scalars(select(Course).order_by(Course.id)).all()
        return [CourseOut(id=c.id, code=c.code, title=c.title, created_at=c.created_at, my_role=mine.get(c.id, "admin"))
                for c in courses]
    rows = db.execute(select(Course, Membership.role).join(Membership, Membership.course_id == Course.id)
                      .where(Membership.user_id == user.id).order_by(Course.id)).all()
    return [CourseOut(id=c.id, code=c.code, title=c.title, created_at=c.created_at, my_role=role) for c, role in rows]


@router.get("/courses/{course_id}", response_model=CourseOut, responses={**ERRORS}, summary="One course (members)")
def get_course(course_id: IdPath, user: CurrentUser, db: DB) -> CourseOut:
    return _course_out(db, user, get_course_for(db, user, course_id))


@router.get("/courses/{course_id}/members", response_model=list[MemberOut], responses={**ERRORS},
            summary="The roster (course teacher)")
def list_members(course_id: IdPath, user: CurrentUser, db: DB) -> list[MemberOut]:
    course = get_course_for(db, user, course_id, "teacher")
    rows = db.execute(select(Membership, User).join(User, User.id == Membership.user_id)
                      .where(Membership.course_id == course.id).order_by(Membership.role.desc(), User.username)).all()
    return [MemberOut(user=UserOut.model_validate(u), role=m.role) for m, u in rows]


@router.post("/courses/{course_id}/members", response_model=MemberAdded, status_code=201, responses={**ERRORS},
             summary="Add a member, creating a student account if the username is new (course teacher)")
def add_member(course_id: IdPath, body: MemberAdd, user: CurrentUser, db: DB, response: Response) -> MemberAdded:
    """201 when the membership is new, 200 when the account was already a member (its role is set
    to ``role``). An existing account keeps its name and email. New teacher accounts: admins only."""
    course = get_course_for(db, user, course_id, "teacher")
    result = accounts.add_member(db, user, course, body.username, body.role, name=body.name, email=body.email)
    if not result.created_membership:
        response.status_code = 200
    member = db.get(User, result.membership.user_id)
    return MemberAdded(user=UserOut.model_validate(member), role=result.membership.role, password=result.password)


_CSV_BODY = csv_request_body("header `username,name,email` (name and email may be left out; ',' or ';' separated)",
                             "username,name,email\nanna,Anna Berg,anna@example.org\n")


@router.post("/courses/{course_id}/members.csv", response_model=RosterReport, responses={**ERRORS},
             openapi_extra=_CSV_BODY, summary="Import a roster CSV as course students (course teacher)")
def import_members(course_id: IdPath, user: CurrentUser, db: DB, text: CsvUpload) -> RosterReport:
    """Valid lines are applied, invalid lines are reported with their line numbers and not applied.
    A file that is not a roster at all (no ``username`` header) is a 422 and nothing is written.
    New accounts get one-time passwords (shown only in this answer); existing accounts are enrolled
    as students; members already in the course are left as they are."""
    course = get_course_for(db, user, course_id, "teacher")
    report = accounts.import_roster(db, course, text)
    return RosterReport(created=report.created, added=report.added, errors=report.errors)


@router.delete("/courses/{course_id}/members/{user_id}", status_code=204, response_class=Response,
               responses={**ERRORS}, summary="Remove a member (course teacher)")
def remove_member(course_id: IdPath, user_id: IdPath, user: CurrentUser, db: DB) -> Response:
    course = get_course_for(db, user, course_id, "teacher")
    accounts.remove_member(db, course, user_id)
    return Response(status_code=204)
