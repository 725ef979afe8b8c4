"""Routes: user accounts. ``UserOut`` is the ``User`` shape of the API contract, used by every router."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import func, select

from backend import accounts
from backend.db.tables import User
from backend.deps import DB, MAX_ID, CurrentUser, SettingsDep, require_global_role
from backend.errors import ERRORS, ApiError

router = APIRouter(tags=["users"])


class UserOut(BaseModel):
    """``User`` = {id, username, name, email, role, must_change_password}."""

    model_config = ConfigDict(from_attributes=True)
    id: int
    username: str
    name: str
    email: str
    role: Literal["admin", "teacher", "student"]
    must_change_password: bool = False  # signed in with a one-time password: the app asks for a new one


class UserCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=2, max_length=64, pattern=accounts.USERNAME_PATTERN,
                          description=accounts.USERNAME_RULE + " (stored in lower case)")
    name: str = Field(default="", max_length=200)
    email: str = Field(default="", max_length=254)
    role: Literal["admin", "teacher", "student"] = "student"
    password: str | None = Field(default=None, min_length=accounts.PASSWORD_MIN, max_length=accounts.PASSWORD_MAX,
                                 description="leave out to get a generated one-time password")


class UserCreated(UserOut):
    password: str | None = Field(default=None, description="the generated one-time password, shown only this once")


class UserPage(BaseModel):
    items: list[UserOut]
    total: int
    limit: int
    offset: int


@router.post("/users", response_model=UserCreated, status_code=201, responses={**ERRORS},
             summary="Create an account (admin: any role; teacher: students only)")
def create_user(body: UserCreate, user: CurrentUser, db: DB) -> UserCreated:
    require_global_role(user, "admin", "teacher")
    if user.role == "teacher" and body.role != "student":
        raise ApiError(403, "teachers can create student accounts only; ask an admin for other roles")
    new, generated = accounts.create_user(db, body.username, body.role, name=body.name, email=body.email,
                                          password=body.password)
    return UserCreated(**UserOut.model_validate(new).model_dump(), password=generated)


@router.get("/users", response_model=UserPage, responses={**ERRORS}, summary="All accounts, paged (admin)")
def list_users(
    user: CurrentUser,
    db: DB,
    settings: SettingsDep,
    limit: Annotated[int, Query(ge=1)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_ID)] = 0,
    role: Literal["admin", "teacher", "student"] | None = None,
) -> UserPage:
    require_global_role(user, "admin")
    limit = min(limit, settings.page_size_max)
    query = select(User)
    if role:
        query = query.where(User.role == role)
    total = db.scalar(select(func.count()).select_from(query.subquery())) or 0
    rows = db.scalars(query.order_by(User.id).limit(limit).offset(offset)).all()
    return UserPage(items=[UserOut.model_validate(r) for r in rows], total=total, limit=limit, offset=offset)
