"""Routes: runs (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["runs"])
