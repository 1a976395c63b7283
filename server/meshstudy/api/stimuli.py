"""Stimulus GLBs: strong ETag (the file's sha256), immutable caching, 304 on If-None-Match."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Header, Response
from fastapi.responses import FileResponse

from meshstudy.api.deps import DbDep
from meshstudy.api.schemas import DbId
from meshstudy.services.errors import NotFoundError
from meshstudy.services.stimuli import stimulus_file

router = APIRouter(prefix="/api", tags=["stimuli"])
CACHE_CONTROL = "public, max-age=31536000, immutable"


def etag_matches(header: str | None, etag: str) -> bool:
    """RFC 9110 If-None-Match: '*' or a list of (possibly weak) entity tags."""
    if not header:
        return False
    if header.strip() == "*":
        return True
    tags = [t.strip().removeprefix("W/") for t in header.split(",")]
    return etag in tags


@router.get("/stimuli/{stimulus_id}.glb", response_class=FileResponse,
            responses={200: {"content": {"model/gltf-binary": {}}}, 304: {"description": "not modified"}})
def get_stimulus(stimulus_id: DbId, db: DbDep, if_none_match: str | None = Header(default=None)) -> Response:
    path, sha = stimulus_file(db, stimulus_id)
    etag = f'"{sha}"'
    headers = {"ETag": etag, "Cache-Control": CACHE_CONTROL}
    if etag_matches(if_none_match, etag):
        return Response(status_code=304, headers=headers)
    if not Path(path).is_file():
        raise NotFoundError(f"the file of stimulus {stimulus_id} is missing on the server: regenerate the study")
    return FileResponse(path, media_type="model/gltf-binary", headers=headers)
