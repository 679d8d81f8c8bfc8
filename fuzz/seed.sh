#!/usr/bin/env bash
# Seed corpora for the fuzz targets (not committed: generated from the repository):
#   corpus/scene: every scene in scenes/ (the default scene included)
#   corpus/obj:   every object of scenes/geometry and scenes/models written by `refshade mesh`
set -euo pipefail
cd "$(dirname "$0")"
mkdir -p corpus/scene corpus/obj
find ../scenes -name '*.toml' -not -path '*/shared/*' -exec cp {} corpus/scene/ \;
cargo build --release --manifest-path ../Cargo.toml -q
for s in ../scenes/geometry/*.toml ../scenes/models/*.toml; do
  for i in 0 1 2 3; do
    ../target/release/refshade mesh "$s" --object "$i" -o "corpus/obj/$(basename "$s" .toml)-$i.obj" 2>/dev/null || true
  done
done
ls corpus/scene | wc -l; ls corpus/obj | wc -l
