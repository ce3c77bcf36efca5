#!/usr/bin/env bash
# Idempotent set-up: system packages (Vulkan driver for SAPIEN, PostgreSQL for tests),
# then a project virtualenv at .venv with Tandem installed in editable mode.
# Safe to run repeatedly: each step checks before it acts.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=.venv
STAMP=$VENV/.tandem-setup-stamp

log() { printf '[setup] %s\n' "$*"; }

need_root() { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null; }
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

vulkan_ok() {
  # SAPIEN 3 needs VK_KHR_external_semaphore_fd, which Debian 12's Mesa 22.3 lacks.
  # Mesa >= 24.3 (bookworm-backports) provides it for lavapipe (software Vulkan).
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [ -n "$v" ] && dpkg --compare-versions "$v" ge 24.3
}

install_system_packages() {
  if ! command -v apt-get >/dev/null; then
    log "no apt-get: skipping system packages (install a Vulkan driver with VK_KHR_external_semaphore_fd yourself)"
    return
  fi
  if ! need_root; then log "not root and no sudo: skipping system packages"; return; fi
  local missing=()
  vulkan_ok || missing+=(vulkan)
  command -v pg_ctlcluster >/dev/null || [ -x /usr/lib/postgresql/15/bin/postgres ] || missing+=(postgres)
  [ -x /usr/bin/chromium ] || missing+=(chromium)  # headless browser for the operator-page tests
  if [ ${#missing[@]} -eq 0 ]; then log "system packages present"; return; fi
  log "installing system packages: ${missing[*]}"
  if grep -q bookworm /etc/os-release 2>/dev/null && ! grep -rqs bookworm-backports /etc/apt/sources.list /etc/apt/sources.list.d/; then
    echo "deb http://deb.debian.org/debian bookworm-backports main" | as_root tee /etc/apt/sources.list.d/tandem-backports.list >/dev/null
  fi
  as_root apt-get update -qq
  export DEBIAN_FRONTEND=noninteractive
  if [[ " ${missing[*]} " == *" vulkan "* ]]; then
    if grep -q bookworm /etc/os-release 2>/dev/null; then
      as_root apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
    else
      as_root apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
    fi
  fi
  if [[ " ${missing[*]} " == *" postgres "* ]]; then
    as_root apt-get install -y -qq postgresql >/dev/null
  fi
  if [[ " ${missing[*]} " == *" chromium "* ]]; then
    as_root apt-get install -y -qq chromium >/dev/null
  fi
}

install_python_env() {
  local want
  want=$(cat pyproject.toml docker/requirements.lock scripts/setup.sh | sha256sum | cut -c1-16)
  if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ]; then log ".venv up to date"; return; fi
  [ -x $VENV/bin/python ] || "$PY" -m venv $VENV
  $VENV/bin/python -m pip install -q --upgrade pip wheel
  # torch first and pinned: the CPU 2.13.0 wheel lies on disk; anything unpinned pulls a CUDA build.
  $VENV/bin/python -m pip install -q torch==2.13.0
  # The runtime dependencies at the versions the lock names (the images install the same), so a
  # fresh machine tests what the last lock tested rather than whatever the registry has today;
  # a change of versions is a change of the lock (scripts/lock_requirements.py), reviewed.
  $VENV/bin/python -m pip install -q -c docker/requirements.lock -e '.[dev]'
  # LeRobot is only needed by the test that loads our LeRobotDataset export with the real package.
  # 0.4.4 is the last release for Python 3.11; it declares torch<2.11 and PyPI's torchvision is a
  # CUDA build, so both go in without their dependency resolution (their runtime deps are in [dev]).
  $VENV/bin/python -m pip install -q --no-deps lerobot==0.4.4 torchvision==0.28.0
  # The top-level packages live in the repo root; a .pth keeps packages added after the editable
  # install importable without reinstalling.
  "$VENV/bin/python" -c 'import site,sys; open(site.getsitepackages()[0]+"/tandem_repo_root.pth","w").write(sys.argv[1]+"\n")' "$PWD"
  echo "$want" > "$STAMP"
  log ".venv ready"
}

install_system_packages
install_python_env
