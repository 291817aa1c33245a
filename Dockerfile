# The birdseye image for fleet batches (deploy/kubernetes/birdseye-batch-job.yaml; also usable
# from Slurm with a container runtime). The build steps are the README's two commands under
# "Fleet batches" (tests/batch.rs checks that they stay the same).
#
#   docker build -t birdseye:0.1.0 .
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --bin birdseye
RUN install -m 0755 target/release/birdseye /usr/local/bin/birdseye

FROM debian:bookworm-slim
# ffmpeg decodes video input; the Vulkan loader finds the GPU's driver (on NVIDIA nodes the
# container toolkit mounts it: NVIDIA_DRIVER_CAPABILITIES includes graphics for Vulkan);
# mesa's lavapipe is the software fallback, where `--backend auto` picks the CPU twins.
RUN apt-get update \
    && apt-get install -y --no-install-recommends ffmpeg libvulkan1 mesa-vulkan-drivers ca-certificates \
    && rm -rf /var/lib/apt/lists/*
ENV NVIDIA_DRIVER_CAPABILITIES=compute,graphics,utility
COPY --from=build /usr/local/bin/birdseye /usr/local/bin/birdseye
CMD ["birdseye", "--help"]
