# The gyrofuse container image: the command line for the cluster manifests
# (deploy/kubernetes/indexed-job.yaml, deploy/argo/workflow.yaml) and, as a second target,
# the Python package for Spark executors. Multi-stage: Rust builds in the first stages,
# the images that ship hold only what runs.
#
#   podman build -t registry.example.com/gyrofuse:0.1.0 .          # the default target: runtime
#   podman build --target python -t registry.example.com/gyrofuse-python:0.1.0 .
#   podman push registry.example.com/gyrofuse:0.1.0
# (docker build/push and `buildah bud` take the same arguments; docker needs `-f Containerfile`.)
# The wheel alone, for an executor image of your own (built on Debian 12: manylinux_2_35, glibc >= 2.35):
#   podman build --target wheel -o dist .        (docker: add -f Containerfile)
#
# CI does not build this file (no registry of base images is reachable there); .ci/image
# builds the same runtime, the release binary and its shared libraries, from scratch and
# runs the Indexed Job's script inside it. See the README, "Deploy".

ARG RUST_VERSION=1.95
ARG DEBIAN=bookworm

# --- build: the release binary ------------------------------------------------------
FROM docker.io/library/rust:${RUST_VERSION}-${DEBIAN} AS builder
WORKDIR /src
# the manifests and the lock first, with empty sources: the dependencies compile in a
# layer of their own, reused while only gyrofuse's sources change
COPY Cargo.toml Cargo.lock ./
COPY python/Cargo.toml python/
COPY deploy/container/stub-sources.sh /usr/local/bin/
RUN sh /usr/local/bin/stub-sources.sh \
    && cargo build --release --locked --bin gyrofuse \
    && rm -rf src python/src benches
COPY . .
# touch: the real sources must be newer than the placeholders' build (whose binary
# prints nothing: the version check tells them apart)
RUN touch src/main.rs src/lib.rs \
    && cargo build --release --locked --bin gyrofuse \
    && ./target/release/gyrofuse --version | grep '^gyrofuse '

# --- build: the Python wheel (abi3: one wheel for CPython 3.9+) ---------------------
FROM builder AS wheel-builder
RUN apt-get update && apt-get install -y --no-install-recommends python3-venv \
    && rm -rf /var/lib/apt/lists/* \
    && python3 -m venv /opt/maturin && /opt/maturin/bin/pip install --no-cache-dir maturin==1.16.0
RUN /opt/maturin/bin/maturin build --release --locked -m python/Cargo.toml --out /wheels

# `--target wheel -o dist`: the wheel file alone
FROM scratch AS wheel
COPY --from=wheel-builder /wheels/ /

# --- the Python package, for Spark executors (and the command line beside it) --------
# Spark's executors also need Java and pyspark: add them here, or install the wheel in
# your Spark image (glibc >= 2.35).
FROM docker.io/library/debian:${DEBIAN}-slim AS python
RUN apt-get update && apt-get install -y --no-install-recommends python3 python3-venv \
    && rm -rf /var/lib/apt/lists/*
COPY --from=wheel-builder /wheels/ /tmp/wheels/
RUN python3 -m venv /opt/gyrofuse \
    && /opt/gyrofuse/bin/pip install --no-cache-dir /tmp/wheels/*.whl \
    && rm -rf /tmp/wheels
COPY --from=builder /src/target/release/gyrofuse /usr/local/bin/gyrofuse
ENV PATH=/opt/gyrofuse/bin:$PATH PYSPARK_PYTHON=/opt/gyrofuse/bin/python
RUN gyrofuse --version && python -c 'import gyrofuse'
CMD ["python"]

# --- the command line: what the manifests run (last, so the default target) ----------
# debian slim, not scratch or distroless: the Indexed Job's script needs /bin/sh, sed
# and cut. The binary needs only glibc and libgcc_s, both in the base.
FROM docker.io/library/debian:${DEBIAN}-slim AS runtime
COPY --from=builder /src/target/release/gyrofuse /usr/local/bin/gyrofuse
RUN gyrofuse --version
# runs as root, like the manifests' volumes expect; set a securityContext (runAsUser,
# fsGroup) where the results volume allows another user
CMD ["gyrofuse", "--help"]
