# The image of deploy/k8s/*.yaml: the workspace built in release, its three binaries on PATH
# (monitor finds plant-proc and controller-proc beside itself for the lockstep check).
#   docker build -f deploy/k8s/Dockerfile -t pendulum-hil:latest .
FROM rust:1.89-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --workspace

FROM debian:bookworm-slim
COPY --from=build /src/target/release/monitor /src/target/release/plant-proc \
     /src/target/release/controller-proc /usr/local/bin/
ENTRYPOINT []
