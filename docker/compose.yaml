# A multi-machine-shaped deployment on one host: PostgreSQL for the index, an S3-compatible
# store for recordings and checkpoints, and the Tandem server. Scale session capacity by running
# more server replicas behind a sticky load balancer (sessions are pinned to the replica that
# spawned their worker).
#   docker compose -f docker/compose.yaml up
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: tandem
      POSTGRES_PASSWORD: ${TANDEM_DB_PASSWORD:?set TANDEM_DB_PASSWORD}
      POSTGRES_DB: tandem
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tandem"]
      interval: 5s
  objects:
    image: minio/minio
    command: server /data
    environment:
      MINIO_ROOT_USER: tandem
      MINIO_ROOT_PASSWORD: ${TANDEM_S3_SECRET:?set TANDEM_S3_SECRET}
    volumes: [objects:/data]
  server:
    build: {context: .., dockerfile: docker/Dockerfile}
    depends_on:
      db: {condition: service_healthy}
      objects: {condition: service_started}
    environment:
      TANDEM_DATABASE_URL: postgresql+psycopg://tandem:${TANDEM_DB_PASSWORD}@db:5432/tandem
      # Keys the API keys' digests; every replica sharing the database needs the same one.
      TANDEM_SECRET: ${TANDEM_SECRET:?set TANDEM_SECRET to 32+ random characters}
      TANDEM_OBJECT_STORE_URL: s3://tandem-recordings
      AWS_ENDPOINT_URL: http://objects:9000
      AWS_ACCESS_KEY_ID: tandem
      AWS_SECRET_ACCESS_KEY: ${TANDEM_S3_SECRET}
    ports: ["8000:8000"]
    volumes: [tandemdata:/var/lib/tandem]
volumes:
  pgdata: {}
  objects: {}
  tandemdata: {}
