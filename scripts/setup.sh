#!/usr/bin/env bash
# Installs everything panotrack needs on a fresh Debian machine (idempotent):
# Debian chromium for the browser tests, a virtual environment in .venv with the package and its
# test extras, Ray (the `ray` extra, for `batch --ray` and its tests: ~15 s from PyPI) and NNCF (the
# `int8` extra: `model fetch` quantises the pose model with it), and the pose model in the cache
# (`panotrack model fetch`: the ONNX, its int8 version, the measured `--backend auto`, and OpenCV's
# sample video vtest.avi for the side/back-view scene people: from an installed Debian opencv-doc,
# else `apt-get download opencv-doc`, no root needed).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ]; then
    echo "[setup] installing Debian chromium (browser tests)"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "[setup] chromium missing: run 'sudo apt-get install chromium' for the browser tests" >&2
  fi
fi

# `model fetch` downloads opencv-doc with apt-get (for vtest.avi): that needs the package lists,
# which a machine that came with chromium may never have fetched
if [ "$(id -u)" = "0" ] && [ ! -f /usr/share/doc/opencv-doc/examples/data/vtest.avi ] \
   && ! apt-cache policy opencv-doc 2>/dev/null | grep -q "Candidate: [0-9]"; then
  echo "[setup] refreshing the Debian package lists (opencv-doc, for the side/back scene people)"
  apt-get update -qq >/dev/null || true
fi

if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv"
  python3 -m venv .venv
fi
echo "[setup] installing panotrack into .venv"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[test,ray,int8]' 2>&1 | grep -v "is ignored" || true
# trackeval (HOTA) without its dependencies: its metadata pulls opencv-python, which would shadow
# the headless OpenCV wheel (FACTS.md); everything it needs at run time is already installed.
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps trackeval==1.3.0 2>&1 | grep -v "is ignored" || true
.venv/bin/python -c "import panotrack.pipeline, panotrack.app, cv2, onnxruntime, viser, filterpy, trackeval" >/dev/null \
  || { echo "[setup] install failed" >&2; exit 1; }

echo "[setup] provisioning the pose model"
.venv/bin/panotrack model fetch
