# Multi-stage build: compile in the Rust image, run from a small Debian image as a non-root
# user. Build with `docker build -t hemibake .`; run with
# `docker run --rm -v "$PWD:/data" hemibake inspect /data/scene.glb`.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
RUN cargo build --release --locked --bin hemibake

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --no-create-home hemibake
COPY --from=build /src/target/release/hemibake /usr/local/bin/hemibake
USER hemibake
ENTRYPOINT ["hemibake"]
CMD ["--help"]
