from fastapi import APIRouter

router = APIRouter(prefix="/captions", tags=["captions"])
