"""Routes: labs (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["labs"])
