# collide serve and collide worker in a container: built from this checkout, SQLite bundled in
# the binary, PostgreSQL reached by URL (docker-compose.yml).
FROM rust:1-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin collide

FROM debian:bookworm-slim
RUN useradd --system --home /data collide && mkdir -p /data /outputs && chown collide /data /outputs
COPY --from=build /src/target/release/collide /usr/local/bin/collide
USER collide
# The working directory holds a process's default folders (with PostgreSQL, ./collide.checkpoints).
WORKDIR /data
VOLUME /data
EXPOSE 8080
# SIGTERM (docker stop) makes the server put running jobs back in the queue before it exits.
STOPSIGNAL SIGTERM
ENTRYPOINT ["collide"]
CMD ["serve"]
