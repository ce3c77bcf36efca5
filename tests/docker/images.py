"""Reading what the images and the compose file run, for the tests beside this module."""

from __future__ import annotations

import json
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

DOCKER_DIR = Path(__file__).resolve().parents[2] / "docker"
DOCKERFILE = DOCKER_DIR / "Dockerfile"
COMPOSE = DOCKER_DIR / "compose.yaml"
TANDEM_IMAGES = ("tandem-server", "tandem-trainer")


@dataclass(frozen=True)
class ImageCommand:
    where: str
    """Which instruction or service runs it, for the failure message."""
    argv: tuple[str, ...]


def _instructions(text: str) -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of a Dockerfile, continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n", " ", "\n".join(
        line for line in text.splitlines() if not line.lstrip().startswith("#")))
    found = []
    for line in joined.splitlines():
        if line.strip():
            keyword, _, rest = line.strip().partition(" ")
            found.append((keyword.upper(), rest.strip()))
    return found


def _exec_form(arguments: str) -> tuple[str, ...]:
    if arguments.startswith("["):
        return tuple(json.loads(arguments))
    return tuple(shlex.split(arguments))


def dockerfile_commands() -> list[ImageCommand]:
    """Every CMD and HEALTHCHECK CMD of every stage."""
    commands = []
    stage = "?"
    for keyword, rest in _instructions(DOCKERFILE.read_text()):
        if keyword == "FROM":
            stage = rest.split(" AS ")[-1] if " AS " in rest else rest
        elif keyword == "CMD":
            commands.append(ImageCommand(f"Dockerfile stage {stage}: CMD", _exec_form(rest)))
        elif keyword == "HEALTHCHECK":
            _, _, command = rest.partition("CMD ")
            commands.append(ImageCommand(f"Dockerfile stage {stage}: HEALTHCHECK",
                                         _exec_form(command.strip())))
    return commands


def compose_document() -> dict[str, Any]:
    loaded = yaml.safe_load(COMPOSE.read_text())
    assert isinstance(loaded, dict)
    return loaded


def compose_commands() -> list[ImageCommand]:
    """The commands and health checks of the services that run a Tandem image."""
    commands = []
    for name, service in compose_document()["services"].items():
        if not str(service.get("image", "")).startswith(TANDEM_IMAGES):
            continue
        if "command" in service:
            commands.append(ImageCommand(f"compose {name}: command", tuple(service["command"])))
        test = service.get("healthcheck", {}).get("test")
        if test:
            assert test[0] == "CMD", f"compose {name}: health check must be exec form"
            commands.append(ImageCommand(f"compose {name}: healthcheck", tuple(test[1:])))
    return commands


def dockerfile_copied_paths() -> set[str]:
    copied: set[str] = set()
    for keyword, rest in _instructions(DOCKERFILE.read_text()):
        if keyword == "COPY":
            sources = shlex.split(rest)[:-1]
            copied.update(source.rstrip("/").removeprefix("./") for source in sources
                          if not source.startswith("--"))
    return copied
