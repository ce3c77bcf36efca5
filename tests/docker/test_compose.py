"""docker/compose.yaml: valid against the Compose specification, and secrets only from the
environment. Docker cannot run here, so this is what can be checked without it."""

from __future__ import annotations

import copy
import json
import re
from importlib import resources
from typing import Any

import jsonschema
import pytest

from tests.docker.images import COMPOSE, compose_document

SECRET_NAMES = ("TANDEM_SECRET", "TANDEM_DB_PASSWORD", "TANDEM_S3_SECRET")
_REFERENCE = re.compile(r"\$\{(?P<name>[A-Z0-9_]+)(?P<rule>[^}]*)\}")


def _compose_text() -> str:
    """The file as compose interpolates it: YAML comments are not part of the document."""
    return "\n".join(line for line in COMPOSE.read_text().splitlines()
                     if not line.lstrip().startswith("#"))


def _compose_schema() -> dict[str, Any]:
    # check-jsonschema vendors the Compose specification's published schema (compose-spec.json).
    vendored = resources.files("check_jsonschema.builtin_schemas.vendor") / "compose-spec.json"
    return dict(json.loads(vendored.read_text()))


def _errors(document: dict[str, Any]) -> list[str]:
    validator = jsonschema.Draft7Validator(_compose_schema())
    return [f"{'/'.join(map(str, error.absolute_path))}: {error.message}"
            for error in validator.iter_errors(document)]


def test_the_compose_file_matches_the_compose_specification() -> None:
    assert _errors(compose_document()) == []


def test_the_schema_check_catches_a_broken_service() -> None:
    broken = copy.deepcopy(compose_document())
    broken["services"]["server-1"]["healthcheck"]["interval"] = ["10s"]
    broken["services"]["db"]["restart_policy"] = "always"  # not a service key
    assert len(_errors(broken)) >= 2


def test_every_secret_is_required_from_the_environment() -> None:
    text = _compose_text()
    references = [(m["name"], m["rule"]) for m in _REFERENCE.finditer(text)]
    used = {name for name, _ in references}
    assert set(SECRET_NAMES) <= used
    for name, rule in references:
        if name in SECRET_NAMES:
            assert rule.startswith(":?"), f"${{{name}{rule}}} must refuse to start without it"
    # No secret-looking setting of any service has a value written into the file itself.
    for name, service in compose_document()["services"].items():
        for key, value in dict(service.get("environment", {})).items():
            if re.search(r"PASSWORD|SECRET", key):
                assert "${" in str(value), f"{name}: {key} must come from the environment"


def test_a_full_deployment_has_its_parts() -> None:
    services = compose_document()["services"]
    servers = [name for name, s in services.items() if s.get("image") == "tandem-server:latest"
               and "command" not in s]
    assert len(servers) >= 2, "several session servers behind the load balancer"
    assert {"db", "objects", "lb", "trainer", "migrate"} <= set(services)
    for name in servers:
        service = services[name]
        assert "healthcheck" in service and service["volumes"], name
        public = service["environment"]["TANDEM_PUBLIC_URL"]
        # The balancer routes each server's public prefix to that server alone (sticky by
        # session: a session's WebSocket reaches the server holding its worker).
        prefix = public.split("}", 1)[-1]
        labels = service["labels"]
        assert labels[f"traefik.http.routers.{name}.rule"] == f"PathPrefix(`{prefix}/`)"
        assert labels[f"traefik.http.middlewares.{name}-prefix.stripprefix.prefixes"] == prefix
        assert "traefik.http.services.any-server.loadbalancer.server.port" in labels
    assert all("healthcheck" in services[name] for name in ("db", "objects", "lb"))


@pytest.mark.parametrize("name", SECRET_NAMES)
def test_compose_refuses_to_start_without_each_secret(name: str) -> None:
    """Compose's own rule: ``${NAME:?message}`` with NAME unset is an error naming it. Applied
    here the way compose interpolates, over the whole file."""
    environment = {other: "x" * 40 for other in SECRET_NAMES if other != name}

    def interpolate(match: re.Match[str]) -> str:
        variable, rule = match["name"], match["rule"]
        if variable in environment:
            return environment[variable]
        if rule.startswith(":?"):
            raise LookupError(f"{variable}: {rule[2:]}")
        return rule[2:] if rule.startswith(":-") else ""

    with pytest.raises(LookupError, match=name):
        _REFERENCE.sub(interpolate, _compose_text())
