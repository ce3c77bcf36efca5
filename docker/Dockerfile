# Tandem server image (session server + session workers + retraining jobs share it).
# Build from the repo root:  docker build -f docker/Dockerfile -t tandem .
FROM python:3.11-slim-bookworm

# SAPIEN 3 needs a Vulkan device with VK_KHR_external_semaphore_fd even without cameras;
# Debian 12's Mesa 22.3 lacks it, bookworm-backports' Mesa (>= 24.3) has it (lavapipe on CPU).
# GPU hosts use the NVIDIA container toolkit's ICD instead and can skip this layer.
RUN echo "deb http://deb.debian.org/debian bookworm-backports main" \
        > /etc/apt/sources.list.d/backports.list \
 && apt-get update \
 && apt-get install -y --no-install-recommends -t bookworm-backports mesa-vulkan-drivers libvulkan1 \
 && apt-get install -y --no-install-recommends build-essential make \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/tandem
# Pass a CPU-only wheel index via PIP_EXTRA_INDEX_URL to avoid the multi-GB CUDA torch on CPU hosts.
ARG PIP_EXTRA_INDEX_URL=""
COPY pyproject.toml README.md ./
COPY protocol ./protocol
COPY sim ./sim
COPY policies ./policies
COPY storage ./storage
COPY server ./server
COPY clients ./clients
COPY migrations ./migrations
RUN pip install --no-cache-dir torch==2.13.0 && pip install --no-cache-dir .

ENV TANDEM_HOST=0.0.0.0 \
    TANDEM_PORT=8000 \
    TANDEM_DATA_DIR=/var/lib/tandem \
    MS_ASSET_DIR=/var/lib/tandem/ms_assets
VOLUME /var/lib/tandem
EXPOSE 8000
CMD ["tandem", "serve", "--host", "0.0.0.0", "--port", "8000"]
