#!/bin/sh
# A Python base image for the Dockerfile on a machine that reaches no image registry (so no
# python:3.11-slim): Debian bookworm bootstrapped with mmdebstrap from this machine's Debian
# sources and `docker import`ed. Debian's python3 lives in a venv on PATH (Debian's own pip
# refuses system installs, PEP 668). This machine's own CAs (/usr/local/share/ca-certificates,
# Debian's place for them) are copied in, so pip inside reaches the package index through the
# same TLS as here, a proxy's CA included. apt accepts a mirror's old Release files (a snapshot
# mirror's Valid-Until has passed).
#
#   tests/make_base_image.sh [TAG]             # as root; default TAG frobot-base:bookworm
#   BASE_IMAGE=frobot-base:bookworm docker-compose build
#
# Needs root, mmdebstrap and a Docker engine (DOCKER_HOST is honoured). MIRROR overrides the
# Debian sources (a URL or a sources file); by default /etc/apt/sources.list.d/debian.sources
# where that names bookworm, else mmdebstrap's own default (deb.debian.org).
set -eu
tag=${1:-frobot-base:bookworm}
sources=/etc/apt/sources.list.d/debian.sources
if [ -z "${MIRROR:-}" ] && [ -f "$sources" ] && grep -q bookworm "$sources"; then
  MIRROR=$sources
fi
command -v mmdebstrap >/dev/null || { echo "make_base_image.sh: needs mmdebstrap (apt-get install mmdebstrap)" >&2; exit 1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# pip inside: the CA bundle of this machine, and this machine's index if one is configured
{
  echo "[global]"
  echo "cert = /etc/ssl/certs/ca-certificates.crt"
  [ -n "${PIP_INDEX_URL:-}" ] && echo "index-url = $PIP_INDEX_URL"
  [ -n "${PIP_EXTRA_INDEX_URL:-}" ] && echo "extra-index-url = $PIP_EXTRA_INDEX_URL"
  [ -n "${PIP_TRUSTED_HOST:-}" ] && echo "trusted-host = $PIP_TRUSTED_HOST"
  true
} > "$tmp/pip.conf"

mmdebstrap --quiet --variant=apt --include=python3,python3-venv,ca-certificates \
  --aptopt='Acquire::Check-Valid-Until "false"' \
  --customize-hook='if [ -d /usr/local/share/ca-certificates ]; then cp -r /usr/local/share/ca-certificates/. "$1/usr/local/share/ca-certificates/"; fi' \
  --customize-hook='chroot "$1" update-ca-certificates >/dev/null 2>&1' \
  --customize-hook="cp $tmp/pip.conf \"\$1/etc/pip.conf\"" \
  --customize-hook='chroot "$1" python3 -m venv /opt/python' \
  --customize-hook='rm -rf "$1"/var/lib/apt/lists/* "$1"/var/cache/apt/*.bin' \
  bookworm "$tmp/rootfs.tar" ${MIRROR:+"$MIRROR"}

docker import \
  --change 'ENV PATH=/opt/python/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'ENV LANG=C.UTF-8' \
  --change 'CMD ["python3"]' \
  "$tmp/rootfs.tar" "$tag" >/dev/null
echo "$tag: $(docker image inspect --format '{{.Size}}' "$tag" | awk '{printf "%.0f MB", $1 / 1e6}')"
