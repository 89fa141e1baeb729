# `docker compose up -d` starts PostgreSQL, collide serve (the API) and one `collide worker`
# (the jobs) on one database; `docker compose up -d --scale worker=4` runs four workers. Settings
# are the COLLIDE_* environment variables of `collide serve --help` and `collide worker --help`.
# Workers on other machines join by running `collide worker --db postgres://…` against the same
# database (see deploy/slurm/collide-worker.sbatch for a cluster); each names itself after its
# container (host:pid), keeps its checkpoint files in its own container, and resumes a job
# another worker left from the state the store holds.
#
# The password below is an example: set POSTGRES_PASSWORD (and the same in COLLIDE_DB) in an
# `.env` file beside this one before the first start. The database is reachable only on the
# compose network; to let workers elsewhere in, publish 5432 on an address they reach, with a
# real password (or certificates) in pg_hba.conf's terms.
#
# The server listens on all interfaces inside the container, which needs either a token or
# COLLIDE_INSECURE; the port is published on the host's loopback address only, so the API is
# reachable from this machine alone. To expose it further, mount a token file (for example as a
# Docker secret), set COLLIDE_TOKEN_FILE to its path, drop COLLIDE_INSECURE, and publish the
# port on the address you want.
#
# Jobs that keep their outputs (`run.keep_outputs`) are written by the worker that ran them and
# served by the API: the `collide-outputs` volume is both's. Workers on other machines need that
# folder shared too (NFS), or keep_outputs off.
x-store: &store
  COLLIDE_DB: "postgres://collide:${POSTGRES_PASSWORD:-collide}@postgres:5432/collide"
  COLLIDE_LEASE_SECONDS: "15"
  COLLIDE_MAX_ATTEMPTS: "3"
  COLLIDE_CHECKPOINT_SECONDS: "300"
  COLLIDE_OUTPUTS_DIR: "/outputs"
  COLLIDE_LOG: "info,sqlx=warn"

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: collide
      POSTGRES_PASSWORD: "${POSTGRES_PASSWORD:-collide}"
      POSTGRES_DB: collide
    command: ["postgres", "-c", "max_connections=300"]
    volumes:
      - collide-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U collide -d collide"]
      interval: 2s
      timeout: 5s
      retries: 30
    restart: unless-stopped

  collide:
    build: .
    image: collide:latest
    command: ["serve"]
    depends_on:
      postgres:
        condition: service_healthy
    environment:
      <<: *store
      COLLIDE_BIND: "0.0.0.0:8080"
      COLLIDE_WORKERS: "0"                # the API alone: the worker service runs the jobs
      COLLIDE_INSECURE: "true"
      COLLIDE_MAX_BODY_BYTES: "67108864"
      COLLIDE_MAX_ENCOUNTERS_PER_BATCH: "10000"
      COLLIDE_MAX_QUEUE: "100000"
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - collide-outputs:/outputs
    # Time for requests in flight to finish before Docker kills the server.
    stop_grace_period: 30s
    restart: unless-stopped

  worker:
    image: collide:latest
    command: ["worker"]
    depends_on:
      collide:
        condition: service_started
    environment:
      <<: *store
      COLLIDE_WORKERS: "1"                # jobs at once per worker container
      COLLIDE_CHECKPOINT_DIR: "/tmp/collide-checkpoints"
    volumes:
      - collide-outputs:/outputs
    # Time for the running jobs to save their state and go back to the queue before Docker
    # kills the worker.
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  collide-postgres:
  collide-outputs:
