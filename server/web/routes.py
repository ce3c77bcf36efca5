"""The browser operator page: static files, the robot/object models it draws, hand layouts, and
the calibration API. `router` is included once by the app factory.

- ``GET /web/`` — the page (``?session=ID#token=T`` joins a session, the token in the fragment
  that no browser sends; without them it offers to create one). Everything it loads is served
  from here: three.js is vendored in ``static/vendor`` so nothing is fetched from elsewhere at
  run time.
- ``GET /web/api/robots/{robot}/model.json`` and ``.../meshes/{id}.bin`` — see `robot_model`.
- ``GET /web/api/objects/{object_id}.json`` and ``.../mesh.bin`` — objects of the object set.
- ``GET /web/hand_layouts.json`` — `protocol.hand_layouts` tables (WebXR joint mapping).
- ``/api/v1/calibrations`` — see `server.web.calibration`.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse, RedirectResponse, Response

from protocol.hand_layouts import layouts_as_json
from server.web import calibration
from server.web.robot_model import MESH_HEADER, RobotModelError, mesh_blob, model_with_colors
from sim.errors import SimError

STATIC_DIR = Path(__file__).resolve().parent / "static"
MEDIA_TYPES = {".js": "text/javascript", ".html": "text/html", ".css": "text/css",
               ".json": "application/json", ".txt": "text/plain"}
CACHE_STATIC = {"Cache-Control": "no-cache"}  # revalidate: a new deploy must not run stale JS
CACHE_MODELS = {"Cache-Control": "public, max-age=3600"}

router = APIRouter(tags=["web"])
router.include_router(calibration.router, prefix="/api/v1")


@router.get("/web", include_in_schema=False)
async def web_root() -> RedirectResponse:
    return RedirectResponse("/web/")


@router.get("/web/", include_in_schema=False)
async def operator_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html", headers=CACHE_STATIC)


@router.get("/web/dashboard", include_in_schema=False)
async def dashboard_page() -> FileResponse:
    """The admins' dashboard: live sessions, the episode browser and review, trends. It asks
    for an API key (a trainer's or an admin's) and calls the REST API with it."""
    return FileResponse(STATIC_DIR / "dashboard.html", media_type="text/html",
                        headers=CACHE_STATIC)


@router.get("/web/static/{path:path}", include_in_schema=False)
async def static_file(path: str) -> FileResponse:
    target = (STATIC_DIR / path).resolve()
    if not target.is_relative_to(STATIC_DIR) or not target.is_file():
        raise HTTPException(404, f"no static file {path!r}")
    media_type = MEDIA_TYPES.get(target.suffix, "application/octet-stream")
    return FileResponse(target, media_type=media_type, headers=CACHE_STATIC)


@router.get("/web/hand_layouts.json")
async def hand_layouts() -> dict[str, Any]:
    """The device hand-joint layouts and their mapping to the protocol's 21 keypoints."""
    return layouts_as_json()


@router.get("/web/api/robots/{robot}/model.json")
async def robot_model_json(robot: str) -> Response:
    """Kinematic tree, coupled joints and visual meshes of `robot`, for the page's renderer."""
    try:
        model = await asyncio.to_thread(model_with_colors, robot)
    except SimError as exc:
        raise HTTPException(404, str(exc)) from None
    except RobotModelError as exc:
        raise HTTPException(500, str(exc)) from None
    return Response(json.dumps(model), media_type="application/json", headers=CACHE_MODELS)


@router.get("/web/api/robots/{robot}/meshes/{mesh_id}.bin")
async def robot_mesh(robot: str, mesh_id: str) -> Response:
    try:
        blob = await asyncio.to_thread(mesh_blob, robot, mesh_id)
    except (SimError, KeyError):
        raise HTTPException(404, f"no mesh {mesh_id!r} of robot {robot!r}") from None
    except RobotModelError as exc:
        raise HTTPException(500, str(exc)) from None
    return Response(blob, media_type="application/octet-stream", headers=CACHE_MODELS)


def _object_blob(object_id: str) -> tuple[bytes, list[float]]:
    from sim.objects.catalog import get_object
    from sim.objects.meshes import object_mesh

    spec = get_object(object_id)
    mesh = object_mesh(spec)
    vertices = np.ascontiguousarray(mesh.vertices, dtype="<f4")
    faces = np.ascontiguousarray(mesh.faces, dtype="<u4")
    blob = MESH_HEADER.pack(len(vertices), len(faces)) + vertices.tobytes() + faces.tobytes()
    return blob, [float(c) for c in spec.color]


@router.get("/web/api/objects/{object_id}.json")
async def object_model(object_id: str) -> dict[str, Any]:
    """Colour and mesh address of a catalog object (task fixtures answer 404: the page draws
    them as markers)."""
    try:
        _, color = await asyncio.to_thread(_object_blob, object_id)
    except SimError:
        raise HTTPException(404, f"{object_id!r} is not an object of the object set") from None
    return {"id": object_id, "color": color, "mesh": f"/web/api/objects/{object_id}/mesh.bin"}


@router.get("/web/api/objects/{object_id}/mesh.bin")
async def object_mesh_blob(object_id: str) -> Response:
    try:
        blob, _ = await asyncio.to_thread(_object_blob, object_id)
    except SimError:
        raise HTTPException(404, f"{object_id!r} is not an object of the object set") from None
    return Response(blob, media_type="application/octet-stream", headers=CACHE_MODELS)


__all__ = ["router"]
