# syntax=docker/dockerfile:1
#
# uplift: the query service (`uplift-server`) and the command line (`uplift`) in one image.
#
# Build from the repository root (the context is the whole workspace; deploy/Dockerfile.dockerignore
# keeps target/, .git and model files out of it — BuildKit reads a <Dockerfile>.dockerignore beside
# the Dockerfile):
#
#   docker build -f deploy/Dockerfile -t uplift:0.1.0 .
#
# The image starts ready: the default model (sRGB, constrained by the Munsell matt atlas) is
# fitted once here, in the builder, and shipped as /models/munsell.uplift (model id `munsell`,
# which `default` also names while it is the only model). Mount
# your own models over /models (read-only) to serve those instead; see deploy/README.md.

ARG RUST_IMAGE=rust:1-slim-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

# ---------------------------------------------------------------------------------------------
FROM ${RUST_IMAGE} AS builder
WORKDIR /src

# The build needs nothing beyond the Rust toolchain (no OpenSSL, no C libraries: axum without
# TLS, pure-Rust image codecs).
COPY . .

# Dependency caching: BuildKit cache mounts keep the crates.io downloads and the compiled
# dependencies between builds, so editing a source file rebuilds only the workspace crates.
# The binaries are copied out of the cache mount in the same step.
RUN --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    --mount=type=cache,target=/src/target,sharing=locked \
    cargo build --release --locked -p uplift-server -p uplift-cli \
 && install -D -m 0755 target/release/uplift-server /out/bin/uplift-server \
 && install -D -m 0755 target/release/uplift /out/bin/uplift

# Bake the default model (~2 s on 2 cores) so that no replica fits it at start-up, with the
# tables that loading would otherwise build (--with-cache: 90 MB instead of 1.9 MB): pods are
# ready in about 50 ms and every process on a node shares the mapped file through the page
# cache. The file name carries no format version (unlike the server's cache file): the binaries
# and the model are built together, and the id stays `munsell`, the same as the farm overlay's.
RUN /out/bin/uplift fit --atlas munsell --quiet --with-cache --out /out/models/munsell.uplift \
        --report /out/models/munsell.fit.json

# ---------------------------------------------------------------------------------------------
FROM ${RUNTIME_IMAGE} AS runtime

LABEL org.opencontainers.image.title="uplift" \
      org.opencontainers.image.description="Constrained spectral uplifting: RGB to reflectance spectra over HTTP (uplift-server) and the uplift command line" \
      org.opencontainers.image.licenses="MIT OR Apache-2.0"

# A fixed non-root uid/gid (10001) so that volume permissions, Kubernetes runAsUser and fsGroup
# can name it. No packages are installed: the HEALTHCHECK below uses bash's /dev/tcp.
RUN groupadd --system --gid 10001 uplift \
 && useradd --system --no-log-init --uid 10001 --gid 10001 --home-dir /nonexistent --no-create-home \
        --shell /usr/sbin/nologin uplift \
 && mkdir -p /var/cache/uplift \
 && chown 10001:10001 /var/cache/uplift

COPY --from=builder /out/bin/ /usr/local/bin/
# Owned by root, mode 0644: the service user can read the models, never write them.
COPY --from=builder /out/models/ /models/

# Where the server fits the default model when it is started with no model at all (then this
# must be writable: a volume or tmpfs). With --models-dir /models it is never touched.
ENV UPLIFT_CACHE_DIR=/var/cache/uplift

USER 10001:10001
EXPOSE 8080

# /healthz answers as soon as the port is bound (models load in the background; /readyz tells
# when they are loaded). Plain bash, no curl: one HTTP/1.0 request over /dev/tcp, pass on 200.
HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
    CMD ["/bin/bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 _ code _ <&3 && [ \"$code\" = 200 ]"]

# SIGTERM: the server stops accepting, finishes in-flight requests within
# UPLIFT_SHUTDOWN_GRACE_MS (default 30 s) and exits 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/uplift-server"]
CMD ["--listen", "0.0.0.0:8080", "--models-dir", "/models"]
