"""Routes: assignments (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["assignments"])
