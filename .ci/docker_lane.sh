#!/usr/bin/env bash
# CI's Docker lane: builds the project image and checks that the quick start study run inside it
# (no network, output through a bind mount, as the image's unprivileged user) gives the same results
# as the same study run outside it.
#
#   .ci/docker_lane.sh build               daemon, base image (reused if present), project image, and a
#                                          check that the build's CA bundle is in no layer of the image
#   .ci/docker_lane.sh check [OUTSIDE_DIR]  quick start in the container; its report must exist and its
#                                          results.parquet equal OUTSIDE_DIR's (a quick start study directory
#                                          run outside; run now by the `logbalance` on PATH if not given)
#   .ci/docker_lane.sh all [OUTSIDE_DIR]    build, then check
#   .ci/docker_lane.sh compare DIR_A DIR_B  only the comparison `check` ends with, of two study directories
#
# `build` can run in the background while other work runs (it is mostly downloads); `check` needs the
# image it built. Each phase starts dockerd itself if no daemon answers (as root, on the unix socket only)
# and stops it again, by its process id, when the phase ends, also on failure; a daemon that was already
# running is left alone. Every step prints how long it took.
#
# Environment (all optional):
#   LOGBALANCE_IMAGE        the project image's tag (default: logbalance)
#   LOGBALANCE_BASE_IMAGE   the Debian bookworm base (default: logbalance-base:bookworm, made by debootstrap
#                           and `docker import` when absent; debian:bookworm-slim where it can be pulled)
#   LOGBALANCE_CA_BUNDLE    the CA bundle the build's HTTPS needs, handed to it as a BuildKit secret
#                           (default: PIP_CERT, REQUESTS_CA_BUNDLE, SSL_CERT_FILE or the system bundle)
#   LOGBALANCE_DOCKER_OUT   where `check` writes (default: ci-artifacts/docker)
set -euo pipefail
cd "$(dirname "$0")/.."

IMAGE=${LOGBALANCE_IMAGE:-logbalance}
BASE_IMAGE=${LOGBALANCE_BASE_IMAGE:-logbalance-base:bookworm}
OUT=${LOGBALANCE_DOCKER_OUT:-ci-artifacts/docker}
PHASE=${1:-}
SOCKET=/var/run/docker.sock
DOCKERD_PID=""

log() { printf '[docker_lane %s] %s\n' "$(date -u +%H:%M:%S)" "$*"; }
die() {
  log "FAILED: $*" >&2
  exit 1
}

# timed NAME CMD...: runs CMD and prints how long it took.
timed() {
  local name=$1 start=$SECONDS
  shift
  log "$name ..."
  "$@"
  log "$name took $((SECONDS - start)) s"
}

stop_daemon() {
  if [[ -n $DOCKERD_PID ]]; then
    log "stopping the dockerd this script started (pid $DOCKERD_PID)"
    kill -TERM "$DOCKERD_PID" 2>/dev/null || true
    local i
    for ((i = 0; i < 60; i++)); do
      kill -0 "$DOCKERD_PID" 2>/dev/null || break
      sleep 0.5
    done
    if kill -0 "$DOCKERD_PID" 2>/dev/null; then
      log "dockerd $DOCKERD_PID did not stop in 30 s; killing it"
      kill -KILL "$DOCKERD_PID" 2>/dev/null || true
    fi
    wait "$DOCKERD_PID" 2>/dev/null || true
    DOCKERD_PID=""
  fi
}
trap stop_daemon EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

start_daemon() {
  [[ -z $DOCKERD_PID ]] || return 0 # this script's daemon, from an earlier phase of `all`
  if docker info >/dev/null 2>&1; then
    log "a Docker daemon is already running; using it and leaving it running"
    return
  fi
  [[ $(id -u) -eq 0 ]] || die "no Docker daemon runs and starting one needs root"
  command -v dockerd >/dev/null || die "no dockerd (Debian: apt-get install -y docker.io)"
  mkdir -p "$OUT"
  dockerd --host "unix://$SOCKET" >"$OUT/dockerd_$PHASE.log" 2>&1 &
  DOCKERD_PID=$!
  local i
  for ((i = 0; i < 60; i++)); do
    docker info >/dev/null 2>&1 && break
    kill -0 "$DOCKERD_PID" 2>/dev/null || {
      DOCKERD_PID=""
      tail -20 "$OUT/dockerd_$PHASE.log" >&2
      die "dockerd exited at start (log: $OUT/dockerd_$PHASE.log)"
    }
    sleep 0.5
  done
  docker info >/dev/null 2>&1 || die "dockerd (pid $DOCKERD_PID) did not answer in 30 s"
  log "started dockerd, pid $DOCKERD_PID, on unix://$SOCKET (log: $OUT/dockerd_$PHASE.log)"
}

# The first Debian mirror of the host's apt sources (deb822 .sources or one-line .list).
debian_mirror() {
  local mirror
  mirror=$(cat /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list \
    2>/dev/null | grep -v '^[[:space:]]*#' | grep -o -E 'https?://[^[:space:]]+/debian/?' | head -1 || true)
  echo "${mirror:-http://deb.debian.org/debian}"
}

# Debian bookworm by debootstrap (minbase), with the apt sources debian:bookworm-slim has, as BASE_IMAGE.
make_base() {
  [[ $(id -u) -eq 0 ]] || die "debootstrap needs root"
  command -v debootstrap >/dev/null || die "no debootstrap (Debian: apt-get install -y debootstrap)"
  local mirror rootfs
  mirror=$(debian_mirror)
  rootfs=$(mktemp -d /tmp/logbalance-rootfs.XXXX)
  log "debootstrap --variant=minbase bookworm from $mirror"
  debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$OUT/debootstrap.log" 2>&1 ||
    die "debootstrap failed (log: $OUT/debootstrap.log)"
  rm -f "$rootfs/etc/apt/sources.list"
  cat >"$rootfs/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $mirror
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: ${mirror%/debian*}/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/* "$rootfs"/tmp/*
  tar -C "$rootfs" -c . | docker import - "$BASE_IMAGE" >/dev/null
  rm -rf "$rootfs"
}

# The CA bundle the build's HTTPS (pip) needs: the host's, which trusts the egress proxy.
ca_bundle() {
  local f
  for f in "${LOGBALANCE_CA_BUNDLE:-}" "${PIP_CERT:-}" "${REQUESTS_CA_BUNDLE:-}" "${SSL_CERT_FILE:-}" \
    /etc/ssl/certs/ca-certificates.crt; do
    if [[ -n $f && -f $f ]]; then
      echo "$f"
      return
    fi
  done
}

# A docker build with BuildKit (for the secret mount): buildx where installed, else a client with
# BuildKit built in (docker.io's 20.10 client, /usr/bin/docker).
buildkit_build() {
  local client
  for client in $(type -a -p docker | awk '!seen[$0]++'); do
    if "$client" buildx version >/dev/null 2>&1; then
      "$client" buildx build --load "$@"
      return
    fi
    if DOCKER_BUILDKIT=1 "$client" build --help 2>&1 | grep -q -- '--secret'; then
      DOCKER_BUILDKIT=1 "$client" build "$@"
      return
    fi
  done
  die "no docker client here builds with BuildKit (needed for the CA secret): install docker buildx"
}

build_image() {
  local ca secret=()
  ca=$(ca_bundle)
  if [[ -n $ca ]]; then
    log "CA bundle for the build's HTTPS (a BuildKit secret, in no layer): $ca"
    secret=(--secret "id=ca,src=$ca")
  fi
  buildkit_build --progress plain --build-arg "BASE=$BASE_IMAGE" "${secret[@]}" -t "$IMAGE" .
}

# Fails if a certificate of the CA bundle that is not one of Debian's public (Mozilla) ones, i.e. the
# host's own CA such as a TLS-intercepting proxy's, is in any layer of the image or in its history. It
# looks for two 64-character lines of each such certificate, as any PEM file holding it contains them: in
# the layers' folders where the storage driver is overlay2 (fast; names the files), else in `docker save`.
check_no_ca_in_image() {
  local ca markers
  ca=$(ca_bundle)
  [[ -n $ca ]] || {
    log "no CA bundle was used; nothing to look for"
    return
  }
  if docker history --no-trunc "$IMAGE" | grep -q -E 'BEGIN CERTIFICATE|ca-certificates\.crt'; then
    die "the image's history names the CA bundle"
  fi
  markers=$(mktemp)
  python3 - "$ca" /usr/share/ca-certificates/mozilla >"$markers" <<'PY'
import pathlib
import re
import sys

PEM = re.compile(r"-----BEGIN CERTIFICATE-----\s*(.*?)\s*-----END CERTIFICATE-----", re.S)


def bodies(text: str) -> set[str]:
    return {"".join(m.group(1).split()) for m in PEM.finditer(text)}


bundle = bodies(pathlib.Path(sys.argv[1]).read_text())
public = set()
for crt in pathlib.Path(sys.argv[2]).glob("*.crt"):
    public |= bodies(crt.read_text())
private = bundle - public
for body in sorted(private):
    print(body[64:128])
    print(body[-128:-64])
print(f"{len(private)} of the bundle's {len(bundle)} certificates are not Debian's public ones", file=sys.stderr)
PY
  if [[ ! -s $markers ]]; then
    rm -f "$markers"
    return 0
  fi
  local driver dirs=() found rc=0
  driver=$(docker image inspect -f '{{.GraphDriver.Name}}' "$IMAGE")
  IFS=: read -r -a dirs <<<"$(docker image inspect -f '{{.GraphDriver.Data.UpperDir}}:{{.GraphDriver.Data.LowerDir}}' "$IMAGE")"
  if [[ $driver == overlay2 && -r ${dirs[0]} ]]; then
    found=$(grep -r -l -a -F -f "$markers" "${dirs[@]}") || rc=$?
    ((rc <= 1)) || die "grep could not read the image's layers"
    rm -f "$markers"
    [[ -z $found ]] || die "the CA bundle is in the image: $found"
    log "none of them in the ${#dirs[@]} layers of $IMAGE"
  else
    local status
    set +e
    docker save "$IMAGE" | grep -a -c -F -f "$markers" >"$markers.count"
    status=("${PIPESTATUS[@]}")
    set -e
    rm -f "$markers"
    ((status[0] == 0 && status[1] <= 1)) || die "docker save | grep failed (${status[*]})"
    [[ $(<"$markers.count") -eq 0 ]] || die "the CA bundle is in the image (docker save)"
    rm -f "$markers.count"
    log "none of them in docker save $IMAGE"
  fi
}

# Debian's docker.io (dockerd and a BuildKit client) and debootstrap, where this machine lacks them.
install_tools() {
  command -v dockerd >/dev/null && command -v debootstrap >/dev/null && return 0
  [[ $(id -u) -eq 0 ]] || die "no dockerd or debootstrap, and installing them needs root"
  command -v apt-get >/dev/null || die "no dockerd or debootstrap, and no apt-get to install them"
  log "installing Debian's docker.io and debootstrap"
  if ! {
    DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
      DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends docker.io debootstrap
  } >"$OUT/apt.log" 2>&1; then
    die "apt-get install docker.io debootstrap failed (log: $OUT/apt.log)"
  fi
}

phase_build() {
  mkdir -p "$OUT"
  timed "installing the tools" install_tools
  timed "starting the daemon" start_daemon
  if docker image inspect "$BASE_IMAGE" >/dev/null 2>&1; then
    log "base image $BASE_IMAGE present; reusing it"
  else
    timed "base image $BASE_IMAGE (debootstrap + docker import)" make_base
  fi
  timed "project image $IMAGE" build_image
  log "image $IMAGE: $(docker image inspect -f '{{.Size}}' "$IMAGE" | awk '{printf "%.2f GB", $1 / 1e9}')"
  timed "searching the image for the build's CA" check_no_ca_in_image
}

# run_in_container RUNS: the quick start and its report, as the image's user, into the host directory RUNS.
run_in_container() {
  local runs=$1
  docker run --rm --network none -v "$runs:/runs" "$IMAGE" \
    run quickstart --out /runs/quickstart --quiet
  docker run --rm --network none -v "$runs:/runs" "$IMAGE" report /runs/quickstart
}

run_outside() {
  command -v logbalance >/dev/null || die "no logbalance on PATH for the outside run (activate the CI venv)"
  logbalance run quickstart --out "$1" --quiet
}

# compare INSIDE OUTSIDE: the same study, and results equal outcome for outcome and number for number
# (logbalance.results.schema.comparable drops the bookkeeping columns).
compare() {
  python - "$1" "$2" <<'PY'
import json
import pathlib
import sys

import pandas as pd

from logbalance.results.schema import comparable

inside, outside = (pathlib.Path(p) for p in sys.argv[1:3])
manifests = [json.loads((d / "manifest.json").read_text()) for d in (inside, outside)]
for d, m in zip((inside, outside), manifests, strict=True):
    v = m["versions"]
    print(f"{d}: study {m['name']} ({m['identity'][:12]}), Python {v['python']}, Drake {v['drake']}")
if manifests[0]["identity"] != manifests[1]["identity"]:
    sys.exit("the two directories hold different studies")
a, b = (comparable(pd.read_parquet(d / "results.parquet")) for d in (inside, outside))
try:
    pd.testing.assert_frame_equal(a, b, check_exact=True)
except AssertionError as e:
    sys.exit(f"results differ between the container and outside:\n{str(e)[:2000]}")
print(f"results.parquet identical in both: {len(a)} scenarios, {len(a.columns)} columns")
PY
}

phase_check() {
  local outside=${1:-} runs user uid
  timed "starting the daemon" start_daemon
  docker image inspect "$IMAGE" >/dev/null 2>&1 || die "no image $IMAGE: run '$0 build' first"
  user=$(docker image inspect -f '{{.Config.User}}' "$IMAGE")
  uid=${user%%:*}
  [[ $uid =~ ^[0-9]+$ && $uid -ne 0 ]] || die "the image's user '$user' is not a numeric non-root uid"
  runs=$(realpath -m "$OUT/runs")
  rm -rf "$runs"
  mkdir -p "$runs"
  if [[ $(id -u) -eq 0 ]]; then
    chown "$user" "$runs"
  elif [[ $(id -u) -ne $uid ]]; then
    die "$runs must be writable by the container's user $user: run as root or as uid $uid"
  fi
  timed "quick start in the container (--network none, as $user)" run_in_container "$runs"
  local f
  for f in report.md report.html results.parquet manifest.json; do
    [[ -s $runs/quickstart/$f ]] || die "the container wrote no $runs/quickstart/$f"
  done
  [[ $(stat -c %u "$runs/quickstart/results.parquet") -eq $uid ]] ||
    die "results.parquet is not owned by the container's uid $uid"
  log "report written: $runs/quickstart/report.md"
  if [[ -z $outside ]]; then
    outside=$OUT/outside_quickstart
    rm -rf "$outside"
    timed "quick start outside the container" run_outside "$outside"
  fi
  timed "comparing with $outside" compare "$runs/quickstart" "$outside"
}

case $PHASE in
  build) phase_build ;;
  check) phase_check "${2:-}" ;;
  all)
    phase_build
    phase_check "${2:-}"
    ;;
  compare)
    [[ $# -eq 3 ]] || die "usage: $0 compare DIR_A DIR_B"
    compare "$2" "$3"
    ;;
  *) die "usage: $0 build | check [OUTSIDE_DIR] | all [OUTSIDE_DIR] | compare DIR_A DIR_B" ;;
esac
