"""The policies and retraining routes through a real server: promote, pin and the 409 it
gives, a history with its actors; a schedule with a bad cron is a 422 naming the field; a job
requested twice is a 409; an unknown job a 404; every refusal the API's one error shape."""

from __future__ import annotations

import uuid

from policies.checkpoints import default_checkpoint_path
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint
from tests.server.live_server import LiveServer, api_client


def _error(response, status: int) -> str:
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"detail", "errors"}
    return str(body["detail"])


def test_promote_pin_and_history_over_rest(live_server: LiveServer) -> None:
    database, store = open_server_storage(f"sqlite:///{live_server.data_dir / 'tandem.db'}",
                                          str(live_server.data_dir))
    try:
        kind = f"grasp_rest_{uuid.uuid4().hex[:6]}"  # a kind of its own on the shared server
        one = register_checkpoint(database, store, kind, default_checkpoint_path("grasp"))
    finally:
        database.close()
    with api_client(live_server) as client:
        assert client.get(f"/api/v1/policies/{kind}").json()["promoted"] == f"{kind}@shipped"
        done = client.post(f"/api/v1/policies/{kind}/promote", json={"version": "1",
                                                                      "reason": "by hand"})
        assert done.status_code == 200, done.text
        assert done.json()["promoted"] == one.label
        assert done.json()["event"]["previous"] == f"{kind}@shipped"
        assert client.post(f"/api/v1/policies/{kind}/pin").json()["pinned"] is True
        assert "pinned" in _error(client.post(f"/api/v1/policies/{kind}/promote",
                                              json={"version": one.version_id}), 409)
        assert "no policy version" in _error(
            client.post(f"/api/v1/policies/{kind}/rollback", json={"version": "7"}), 404)
        _error(client.post(f"/api/v1/policies/{kind}/demote"), 422)
        history = client.get(f"/api/v1/policies/{kind}").json()["history"]
        assert [(e["action"], e["actor"]) for e in history] == [("pinned", "admin"),
                                                                ("promoted", "admin")]


def test_schedules_and_jobs_refuse_bad_input(live_server: LiveServer) -> None:
    with api_client(live_server) as client:
        assert "minute" in _error(client.put("/api/v1/retraining/schedules/insertion",
                                             json={"cron": "61 * * * *"}), 422)
        _error(client.put("/api/v1/retraining/schedules/insertion",
                          json={"corrective_episodes": 0}), 422)
        _error(client.put("/api/v1/retraining/schedules/no_such_task", json={}), 422)
        assert "'--database-url' is not an option" in _error(client.put(
            "/api/v1/retraining/schedules/insertion", json={"config": {"retrain_args": [
                "--epochs", "3", "--database-url=sqlite:////tmp/elsewhere.db"]}}), 422)
        saved = client.put("/api/v1/retraining/schedules/insertion",
                           json={"enabled": False, "corrective_episodes": 5,
                                 "cron": "0  3 * * 1", "config": {
                                     "gate_margin": 0.05, "gate_grasp_handoff": False}})
        assert saved.status_code == 200, saved.text
        assert saved.json()["cron"] == "0 3 * * 1"
        assert saved.json()["config"] == {"retrain_args": [], "gate_margin": 0.05,
                                          "gate_grasp_handoff": False}
        _error(client.put("/api/v1/retraining/schedules/insertion",
                          json={"config": {"gate_grasp_handoff": "no"}}), 422)
        job = client.post("/api/v1/retraining/jobs", json={"task": "insertion"})
        if job.status_code == 409:  # the matrix's job of this task, on the shared server
            job_id = client.get("/api/v1/retraining/jobs",
                                params={"task": "insertion"}).json()["items"][0]["id"]
            client.post(f"/api/v1/retraining/jobs/{job_id}/cancel")
            job = client.post("/api/v1/retraining/jobs", json={"task": "insertion"})
        assert job.status_code == 201, job.text
        assert job.json()["status"] == "queued" and job.json()["trigger"] == "request"
        assert "already has a queued or running job" in _error(
            client.post("/api/v1/retraining/jobs", json={"task": "insertion"}), 409)
        cancelled = client.post(f"/api/v1/retraining/jobs/{job.json()['id']}/cancel").json()
        assert cancelled["status"] == "cancelled" and cancelled["error"]
        _error(client.get(f"/api/v1/retraining/jobs/{uuid.uuid4()}"), 404)
        _error(client.get("/api/v1/retraining/jobs/not-a-uuid"), 422)
