"""Routes: auth (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["auth"])
