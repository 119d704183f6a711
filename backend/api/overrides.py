from fastapi import APIRouter

router = APIRouter(prefix="/overrides", tags=["overrides"])
