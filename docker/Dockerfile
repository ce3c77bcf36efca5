# Tandem images, built from the repository root with the same pyproject.toml as `make test` and
# the versions it tested (docker/requirements.lock, written by scripts/lock_requirements.py):
#
#   docker build -f docker/Dockerfile --target server  -t tandem-server .
#   docker build -f docker/Dockerfile --target trainer -t tandem-trainer .
#   # GPU hosts: the CUDA torch wheel (training selects CUDA + NCCL when a GPU is visible)
#   docker build -f docker/Dockerfile --target trainer -t tandem-trainer:cuda \
#       --build-arg TORCH_INDEX_URL=https://download.pytorch.org/whl/cu126 .
#
# Both targets hold the same code: a session server spawns session workers from it, and a
# trainer runs retraining jobs (torchrun) from it. What differs is the command and, for the CUDA
# variant, the torch wheel. The simulation stays on PhysX's CPU backend everywhere: each session
# steps one scene, and GPU PhysX pays off only for batches of scenes (docs/deployment.md).

ARG PYTHON_IMAGE=python:3.11-slim-bookworm
FROM ${PYTHON_IMAGE} AS base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# SAPIEN 3 needs a Vulkan device with VK_KHR_external_semaphore_fd even without cameras;
# Debian 12's Mesa 22.3 lacks it, bookworm-backports' Mesa (>= 24.3) has it (lavapipe on CPU).
# On GPU hosts the NVIDIA container toolkit mounts the driver's Vulkan ICD over it.
RUN echo "deb http://deb.debian.org/debian bookworm-backports main" \
        > /etc/apt/sources.list.d/backports.list \
 && apt-get update \
 && apt-get install -y --no-install-recommends -t bookworm-backports \
        mesa-vulkan-drivers=24.* libvulkan1=1.* \
 && apt-get install -y --no-install-recommends build-essential=12.* \
 && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 1000 tandem \
 && mkdir -p /var/lib/tandem && chown tandem:tandem /var/lib/tandem

WORKDIR /opt/tandem
# CPU hosts: the CPU wheel (the CUDA build is several GB). GPU hosts pass a CUDA index.
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
COPY docker/requirements.lock docker/requirements.lock
RUN pip install --no-cache-dir --index-url "${TORCH_INDEX_URL}" torch==2.13.0
COPY pyproject.toml README.md ./
COPY protocol ./protocol
COPY sim ./sim
COPY policies ./policies
COPY storage ./storage
COPY server ./server
COPY clients ./clients
COPY migrations ./migrations
COPY alembic.ini ./
RUN pip install --no-cache-dir -c docker/requirements.lock .

# The robot's mimic-joint URDF copy and ManiSkill's assets live under MS_ASSET_DIR; the data
# volume keeps them with the recordings, so a replacement container does not rebuild them.
ENV TANDEM_DATA_DIR=/var/lib/tandem \
    MS_ASSET_DIR=/var/lib/tandem/ms_assets \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility,graphics \
    PYTHONUNBUFFERED=1
VOLUME /var/lib/tandem
USER 1000:1000

FROM base AS server
ENV TANDEM_HOST=0.0.0.0 \
    TANDEM_PORT=8000
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]
CMD ["tandem", "serve", "--host", "0.0.0.0", "--port", "8000"]

FROM base AS trainer
# A trainer claims queued retraining jobs from the shared database and runs each under torchrun
# (CUDA + NCCL where a GPU is visible, gloo on CPU).
CMD ["tandem", "retraining", "worker"]
