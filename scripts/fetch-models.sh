#!/usr/bin/env bash
# Fetch the MediaPipe hand models (palm detector + 21-landmark model, lite and full) from the
# mediapipe==0.10.21 wheel on PyPI (Apache-2.0; later wheels no longer contain them), check their
# sha256s and install them with the wheel's LICENSE into $STEREOTYPE_MODELS
# (default: ${XDG_CACHE_HOME:-$HOME/.cache}/stereotype/models). Idempotent: when every file is
# already there with the right hash, nothing is downloaded.
# Recipe and hashes: shared/data/hands/mediapipe_reference/README.md.
set -euo pipefail

DEST="${STEREOTYPE_MODELS:-${XDG_CACHE_HOME:-$HOME/.cache}/stereotype/models}"
WHEEL=mediapipe-0.10.21-cp311-cp311-manylinux_2_28_x86_64.whl
WHEEL_SHA256=05dc4a9e593655a79558d05d6227d31018c2537a4bd3362b51e230cf22aecfe3

# name  sha256  member of the wheel
MODELS=(
  "hand_landmark_full.tflite 11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3 mediapipe/modules/hand_landmark/hand_landmark_full.tflite"
  "hand_landmark_lite.tflite 048edd3645c9bf7397d19a9f6e3a42957d6e414c9bea6598030a2e9b624156e6 mediapipe/modules/hand_landmark/hand_landmark_lite.tflite"
  "palm_detection_full.tflite 1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54 mediapipe/modules/palm_detection/palm_detection_full.tflite"
  "palm_detection_lite.tflite e9a4aaddf90dda56a87235303cf00e4c2d3fb28725f68fd88772997dac905c18 mediapipe/modules/palm_detection/palm_detection_lite.tflite"
)

sha() { sha256sum "$1" | cut -d' ' -f1; }

all_present() {
  [ -f "$DEST/LICENSE" ] || return 1
  local entry name hash member
  for entry in "${MODELS[@]}"; do
    read -r name hash member <<<"$entry"
    [ -f "$DEST/$name" ] && [ "$(sha "$DEST/$name")" = "$hash" ] || return 1
  done
}

if all_present; then
  echo "hand models: present and verified in $DEST"
  exit 0
fi

for tool in pip unzip sha256sum; do
  command -v "$tool" >/dev/null || { echo "fetch-models: '$tool' is needed" >&2; exit 1; }
done

TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

echo "mediapipe==0.10.21 --hash=sha256:$WHEEL_SHA256" >"$TMP/requirements.txt"
echo "hand models: downloading the mediapipe 0.10.21 wheel with pip"
pip download --quiet --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
  --python-version 3.11 --implementation cp --abi cp311 --require-hashes \
  -r "$TMP/requirements.txt" -d "$TMP"

mkdir -p "$TMP/x"
members=(mediapipe-0.10.21.dist-info/LICENSE)
for entry in "${MODELS[@]}"; do
  read -r name hash member <<<"$entry"
  members+=("$member")
done
unzip -q -j -o "$TMP/$WHEEL" "${members[@]}" -d "$TMP/x"

for entry in "${MODELS[@]}"; do
  read -r name hash member <<<"$entry"
  got="$(sha "$TMP/x/$name")"
  if [ "$got" != "$hash" ]; then
    echo "fetch-models: $name has sha256 $got, expected $hash" >&2
    exit 1
  fi
done

mkdir -p "$DEST"
for entry in "${MODELS[@]}"; do
  read -r name hash member <<<"$entry"
  install -m 0644 "$TMP/x/$name" "$DEST/$name"
done
install -m 0644 "$TMP/x/LICENSE" "$DEST/LICENSE"
cat >"$DEST/README.txt" <<'TXT'
MediaPipe hand models, unmodified, from the mediapipe==0.10.21 wheel on PyPI
(mediapipe/modules/hand_landmark/*.tflite, mediapipe/modules/palm_detection/*.tflite).
Copyright The MediaPipe Authors, Apache License 2.0 (LICENSE, from the wheel's dist-info).
Installed by stereotype's scripts/fetch-models.sh.
TXT
all_present || { echo "fetch-models: verification after install failed" >&2; exit 1; }
echo "hand models: installed and verified in $DEST"
