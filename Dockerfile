# Multi-stage build: compile in the Rust image, run from a small Debian image as a non-root
# user. The image runs the HTTP service, bound to 0.0.0.0 inside the container only (not a
# loopback address, so it needs a token: HEMIBAKE_TOKEN); publish the port to the host's
# loopback so it stays local, and keep the job store in a volume:
#
#   docker build -t hemibake .
#   docker run --rm -p 127.0.0.1:8080:8080 -e HEMIBAKE_TOKEN=… -v hemibake-data:/var/lib/hemibake hemibake
#   docker run --rm -v "$PWD:/data" hemibake bake /data/scene.glb -o /data/baked.glb
FROM rust:1-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
# The web page, compiled into the binary (include_str!).
COPY web ./web
RUN cargo build --release --locked --bin hemibake

FROM debian:bookworm-slim
# curl only for the HEALTHCHECK.
RUN apt-get update \
    && apt-get install -y --no-install-recommends curl \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --no-create-home hemibake \
    && install -d -o hemibake -g hemibake /var/lib/hemibake
COPY --from=build /src/target/release/hemibake /usr/local/bin/hemibake
# The job store (SQLite: jobs, uploads, results); mount a volume here to keep it.
ENV HEMIBAKE_DATA_DIR=/var/lib/hemibake
VOLUME /var/lib/hemibake
USER hemibake
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=5s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
# SIGTERM (docker stop) cancels running jobs and exits 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["hemibake"]
CMD ["serve", "--addr", "0.0.0.0:8080"]
