"""Routes: users (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["users"])
