# The logbalance study pipeline in a container: Debian bookworm's Python 3.11, on which pip resolves
# Drake 1.51.1 (the version the committed numbers were measured with). Build and run (README "Docker"):
#   DOCKER_BUILDKIT=1 docker build -t logbalance .
#   mkdir -p runs && docker run --rm --network none -v "$PWD/runs:/runs" logbalance run quickstart --out /runs/quickstart
# BASE is Debian bookworm, pulled (debian:bookworm-slim) or built by debootstrap and `docker import`
# (.ci/docker_lane.sh). Behind a TLS-intercepting proxy, pass its CA bundle as a BuildKit secret,
#   --secret id=ca,src=/etc/ssl/certs/ca-certificates.crt
# which pip reads while installing and which no layer keeps.
ARG BASE=debian:bookworm-slim
FROM ${BASE}
# The unprivileged user the studies run as; a bind-mounted output directory must be writable for it.
ARG UID=1000

# Debian's Python and the shared libraries libdrake.so links that a minimal Debian lacks (libglib-2.0.so.0).
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3 python3-venv libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/* \
    && python3 -m venv /opt/venv \
    && groupadd --gid "$UID" logbalance \
    && useradd --create-home --uid "$UID" --gid "$UID" logbalance

ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg

# The dependencies alone, read from pyproject.toml (its [project] dependencies and [build-system] requires):
# this layer is rebuilt only when pyproject.toml changes, not when the source does.
WORKDIR /app
COPY pyproject.toml ./
RUN --mount=type=secret,id=ca \
    if [ -f /run/secrets/ca ]; then export PIP_CERT=/run/secrets/ca; fi \
    && python3 -c 'import tomllib; t = tomllib.load(open("pyproject.toml", "rb")); print("\n".join(t["project"]["dependencies"] + t["build-system"]["requires"]))' > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

# The project itself, offline: no dependency and no build requirement is fetched again.
COPY . ./
RUN pip install --no-cache-dir --no-deps --no-build-isolation . \
    && rm -rf build ./*.egg-info

USER ${UID}:${UID}
WORKDIR /home/logbalance
ENTRYPOINT ["logbalance"]
CMD ["--help"]
