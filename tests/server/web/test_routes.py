"""The page's HTTP side through a real `tandem serve`: files, models, layouts, objects."""

from __future__ import annotations

import httpx

from protocol.hand_layouts import layouts_as_json
from server.web.routes import STATIC_DIR as STATIC
from tests.server.live_server import LiveServer


def _get(server: LiveServer, path: str) -> httpx.Response:
    return httpx.get(f"{server.base_url}{path}", timeout=60, trust_env=False)


def test_page_and_its_modules_are_served_locally(live_server: LiveServer) -> None:
    page = _get(live_server, "/web/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/web/static/js/app.js">' in page.text
    module = _get(live_server, "/web/static/js/app.js")
    assert module.headers["content-type"].startswith("text/javascript")
    three = _get(live_server, "/web/static/vendor/three.module.js")
    assert three.status_code == 200 and "three.core.js" in three.text
    # Nothing is fetched from elsewhere: no absolute URL in the page or its own modules.
    for name in ("index.html", *(f"js/{p.name}" for p in (STATIC / "js").glob("*.js"))):
        # The SVG namespace is a name that is never fetched, not a place.
        text = (STATIC / name).read_text().replace("http://www.w3.org/2000/svg", "")
        assert "http://" not in text and "https://" not in text, name
    redirect = _get(live_server, "/web")
    assert redirect.status_code == 307 and redirect.headers["location"] == "/web/"


def test_static_files_cannot_escape_their_folder(live_server: LiveServer) -> None:
    for path in ("/web/static/../routes.py", "/web/static/%2e%2e/routes.py",
                 "/web/static/js/nope.js", "/web/static/"):
        assert _get(live_server, path).status_code == 404, path


def test_robot_model_and_meshes(live_server: LiveServer) -> None:
    model = _get(live_server, "/web/api/robots/panda/model.json").json()
    assert model["robot"] == "panda" and model["base_link"] == "panda_link0"
    mesh_id = model["links"][0]["visuals"][0]["mesh"]
    blob = _get(live_server, f"/web/api/robots/panda/meshes/{mesh_id}.bin")
    assert blob.headers["content-type"] == "application/octet-stream" and len(blob.content) > 8
    assert _get(live_server, "/web/api/robots/nope/model.json").status_code == 404
    assert _get(live_server, "/web/api/robots/panda/meshes/m999.bin").status_code == 404


def test_hand_layouts_are_the_protocols(live_server: LiveServer) -> None:
    assert _get(live_server, "/web/hand_layouts.json").json() == layouts_as_json()


def test_objects_of_the_object_set_have_meshes_and_fixtures_do_not(
        live_server: LiveServer) -> None:
    info = _get(live_server, "/web/api/objects/box_00.json").json()
    assert len(info["color"]) == 4
    assert len(_get(live_server, info["mesh"]).content) > 8
    assert _get(live_server, "/web/api/objects/box.json").status_code == 404  # a task fixture
