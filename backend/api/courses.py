"""Routes: courses (placeholder until built)."""

from fastapi import APIRouter

router = APIRouter(tags=["courses"])
