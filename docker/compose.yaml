# A full Tandem deployment: PostgreSQL (the index), an S3-compatible store (MinIO: recordings and
# checkpoints), three session servers behind Traefik, and a trainer. docs/deployment.md explains
# each part and how to size it.
#
#   export TANDEM_SECRET=$(openssl rand -hex 32) TANDEM_DB_PASSWORD=... TANDEM_S3_SECRET=...
#   docker compose -f docker/compose.yaml up -d
#
# Secrets come only from the environment: every one is `${NAME:?...}`, so compose refuses to
# start without it instead of running with a default.
#
# Routing. A session lives in the worker process of the server that created it, so its operator
# WebSocket must reach that server: each server announces its own public prefix
# (TANDEM_PUBLIC_URL, .../servers/<name>), which Traefik routes to it alone. Every other request
# (REST, the pages) may go to any server, since all of them read the same database; those are
# balanced with a sticky cookie so one browser keeps talking to one server.
name: tandem

x-tandem-environment: &tandem-environment
  TANDEM_DATABASE_URL: postgresql+psycopg://tandem:${TANDEM_DB_PASSWORD:?set TANDEM_DB_PASSWORD}@db:5432/tandem
  # Keys the API keys' digests: every server sharing the database needs the same one.
  TANDEM_SECRET: ${TANDEM_SECRET:?set TANDEM_SECRET to 32+ random characters}
  TANDEM_OBJECT_STORE_URL: s3://tandem
  AWS_ENDPOINT_URL: http://objects:9000
  AWS_ACCESS_KEY_ID: tandem
  AWS_SECRET_ACCESS_KEY: ${TANDEM_S3_SECRET:?set TANDEM_S3_SECRET}
  AWS_DEFAULT_REGION: us-east-1
  TANDEM_ALLOWED_ORIGINS: ${TANDEM_PUBLIC_ORIGIN:-http://localhost:8080}

x-server-environment: &server-environment
  <<: *tandem-environment
  # Servers queue retraining jobs (their triggers, REST requests); the trainer runs them.
  TANDEM_RETRAIN__RUN_JOBS: "false"

x-session-server: &session-server
  build: {context: .., dockerfile: docker/Dockerfile, target: server}
  image: tandem-server:latest
  restart: unless-stopped
  depends_on:
    migrate: {condition: service_completed_successfully}
    bucket: {condition: service_completed_successfully}
  healthcheck:
    test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]
    interval: 10s
    timeout: 5s
    start_period: 60s
    retries: 3
  # Session workers are processes of the server: give it the cores (sizing: docs/deployment.md).
  cpus: ${TANDEM_SERVER_CPUS:-4}

services:
  db:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: tandem
      POSTGRES_PASSWORD: ${TANDEM_DB_PASSWORD:?set TANDEM_DB_PASSWORD}
      POSTGRES_DB: tandem
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tandem -d tandem"]
      interval: 5s
      timeout: 3s
      retries: 10

  objects:
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    restart: unless-stopped
    command: ["server", "/data"]
    environment:
      MINIO_ROOT_USER: tandem
      MINIO_ROOT_PASSWORD: ${TANDEM_S3_SECRET:?set TANDEM_S3_SECRET}
    volumes: [objects:/data]
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 10

  bucket:
    # One-shot: the bucket the servers write recordings and checkpoints into.
    image: minio/mc:RELEASE.2025-04-16T18-13-26Z
    depends_on:
      objects: {condition: service_healthy}
    environment:
      MC_HOST_store: http://tandem:${TANDEM_S3_SECRET:?set TANDEM_S3_SECRET}@objects:9000
    entrypoint: ["mc", "mb", "--ignore-existing", "store/tandem"]
    restart: "no"

  migrate:
    # One-shot: the schema is upgraded once, before any server starts (servers upgrading
    # concurrently would race on the revision table).
    build: {context: .., dockerfile: docker/Dockerfile, target: server}
    image: tandem-server:latest
    depends_on:
      db: {condition: service_healthy}
    environment: *tandem-environment
    command: ["tandem", "db", "upgrade"]
    restart: "no"

  server-1:
    <<: *session-server
    environment:
      <<: *server-environment
      TANDEM_SERVER_ID: server-1
      TANDEM_PUBLIC_URL: ${TANDEM_PUBLIC_ORIGIN:-http://localhost:8080}/servers/server-1
    volumes: [server-1-data:/var/lib/tandem]
    labels:
      traefik.enable: "true"
      traefik.http.routers.server-1.rule: PathPrefix(`/servers/server-1/`)
      traefik.http.routers.server-1.middlewares: server-1-prefix
      traefik.http.routers.server-1.service: server-1
      traefik.http.middlewares.server-1-prefix.stripprefix.prefixes: /servers/server-1
      traefik.http.services.server-1.loadbalancer.server.port: "8000"
      traefik.http.routers.any-server.rule: PathPrefix(`/`)
      traefik.http.routers.any-server.priority: "1"
      traefik.http.routers.any-server.service: any-server
      traefik.http.services.any-server.loadbalancer.server.port: "8000"
      traefik.http.services.any-server.loadbalancer.sticky.cookie.name: tandem_server
      traefik.http.services.any-server.loadbalancer.healthcheck.path: /healthz

  server-2:
    <<: *session-server
    environment:
      <<: *server-environment
      TANDEM_SERVER_ID: server-2
      TANDEM_PUBLIC_URL: ${TANDEM_PUBLIC_ORIGIN:-http://localhost:8080}/servers/server-2
    volumes: [server-2-data:/var/lib/tandem]
    labels:
      traefik.enable: "true"
      traefik.http.routers.server-2.rule: PathPrefix(`/servers/server-2/`)
      traefik.http.routers.server-2.middlewares: server-2-prefix
      traefik.http.routers.server-2.service: server-2
      traefik.http.middlewares.server-2-prefix.stripprefix.prefixes: /servers/server-2
      traefik.http.services.server-2.loadbalancer.server.port: "8000"
      traefik.http.services.any-server.loadbalancer.server.port: "8000"

  server-3:
    <<: *session-server
    environment:
      <<: *server-environment
      TANDEM_SERVER_ID: server-3
      TANDEM_PUBLIC_URL: ${TANDEM_PUBLIC_ORIGIN:-http://localhost:8080}/servers/server-3
    volumes: [server-3-data:/var/lib/tandem]
    labels:
      traefik.enable: "true"
      traefik.http.routers.server-3.rule: PathPrefix(`/servers/server-3/`)
      traefik.http.routers.server-3.middlewares: server-3-prefix
      traefik.http.routers.server-3.service: server-3
      traefik.http.middlewares.server-3-prefix.stripprefix.prefixes: /servers/server-3
      traefik.http.services.server-3.loadbalancer.server.port: "8000"
      traefik.http.services.any-server.loadbalancer.server.port: "8000"

  lb:
    image: traefik:v3.3
    restart: unless-stopped
    command:
      - --providers.docker=true
      - --providers.docker.exposedbydefault=false
      - --providers.docker.constraints=Label(`com.docker.compose.project`,`tandem`)
      - --entrypoints.web.address=:8080
      - --ping=true
    ports: ["${TANDEM_HTTP_PORT:-8080}:8080"]
    volumes: ["/var/run/docker.sock:/var/run/docker.sock:ro"]
    depends_on:
      server-1: {condition: service_healthy}
      server-2: {condition: service_healthy}
      server-3: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "traefik", "healthcheck", "--ping"]
      interval: 10s
      timeout: 5s
      retries: 3

  trainer:
    # `tandem retraining worker`: claims the queued retraining jobs (each runs once across all
    # trainers and servers) and runs each in a process of its own.
    # On a GPU host build the CUDA variant (docker/Dockerfile) and uncomment `gpus`.
    build: {context: .., dockerfile: docker/Dockerfile, target: trainer}
    image: tandem-trainer:latest
    restart: unless-stopped
    depends_on:
      migrate: {condition: service_completed_successfully}
      bucket: {condition: service_completed_successfully}
    environment: *tandem-environment
    volumes: [trainer-data:/var/lib/tandem]
    # gpus: all

volumes:
  pgdata: {}
  objects: {}
  server-1-data: {}
  server-2-data: {}
  server-3-data: {}
  trainer-data: {}
