# `docker compose up -d` starts collide serve with its SQLite database on a named volume.
# Settings are the COLLIDE_* environment variables of `collide serve --help`.
#
# The server listens on all interfaces inside the container, which needs either a token or
# COLLIDE_INSECURE; the port is published on the host's loopback address only, so the API is
# reachable from this machine alone. To expose it further, mount a token file (for example as a
# Docker secret), set COLLIDE_TOKEN_FILE to its path, drop COLLIDE_INSECURE, and publish the
# port on the address you want.
services:
  collide:
    build: .
    image: collide:latest
    command: ["serve"]
    environment:
      COLLIDE_BIND: "0.0.0.0:8080"
      COLLIDE_DB: "/data/collide.db"
      COLLIDE_WORKERS: "1"
      COLLIDE_INSECURE: "true"
      COLLIDE_MAX_BODY_BYTES: "67108864"
      COLLIDE_MAX_ENCOUNTERS_PER_BATCH: "10000"
      COLLIDE_MAX_QUEUE: "100000"
      COLLIDE_LEASE_SECONDS: "15"
      COLLIDE_MAX_ATTEMPTS: "3"
      COLLIDE_CHECKPOINT_SECONDS: "300"   # checkpoints go beside the database, on the volume
      COLLIDE_LOG: "info,sqlx=warn"
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - collide-data:/data
    # Time for running jobs to stop and go back to the queue before Docker kills the server.
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  collide-data:
