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
# corpus/gltf: small valid glTF files (JSON with a data: buffer, and the same as .glb) that
# cover the reader's paths: indices, normals, a sparse accessor, instancing, a morph target,
# a camera and a light; libFuzzer mutates them
# corpus/image: refshade's own EXR, PNG and AOV files of a small scene
mkdir -p corpus/gltf corpus/image
python3 - <<'PY'
import base64, json, struct
pos = [1,0,0, -1,0,0, 0,1,0, 0,-1,0, 0,0,1, 0,0,-1]
idx = [0,2,4, 2,1,4, 1,3,4, 3,0,4, 2,0,5, 1,2,5, 3,1,5, 0,3,5]
inst = [-1,0,0, 1,0,0]
rot = [0,0,0,1, 0,0.38268343,0,0.9238795]
bin_ = struct.pack("<18f", *pos) + struct.pack("<18f", *pos) + struct.pack("<24H", *idx) \
    + struct.pack("<6f", *inst) + struct.pack("<8f", *rot) + struct.pack("<B3x", 4) + struct.pack("<3f", 0, 0, 0.5)
views = [(0, 72), (72, 72), (144, 48), (192, 24), (216, 32), (248, 1), (252, 12)]
g = {"asset": {"version": "2.0"}, "scene": 0,
     "extensionsUsed": ["KHR_lights_punctual", "EXT_mesh_gpu_instancing"],
     "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 20}]}},
     "scenes": [{"nodes": [0, 1, 2]}],
     "nodes": [{"mesh": 0, "weights": [0.5], "extensions": {"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": 4, "ROTATION": 5}}}},
               {"camera": 0, "translation": [0, 0, 6]},
               {"translation": [2, 3, 4], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
     "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "zfar": 50}}],
     "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2,
                                 "targets": [{"POSITION": 3}]}], "weights": [0.0]}],
     "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3", "min": [-1,-1,-1], "max": [1,1,1]},
        {"bufferView": 1, "componentType": 5126, "count": 6, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5123, "count": 24, "type": "SCALAR"},
        {"componentType": 5126, "count": 6, "type": "VEC3", "min": [0,0,0], "max": [0,0,0.5],
         "sparse": {"count": 1, "indices": {"bufferView": 5, "componentType": 5121}, "values": {"bufferView": 6}}},
        {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"},
        {"bufferView": 4, "componentType": 5126, "count": 2, "type": "VEC4"}],
     "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": l} for o, l in views]}
j = dict(g, buffers=[{"byteLength": len(bin_), "uri": "data:application/octet-stream;base64," + base64.b64encode(bin_).decode()}])
open("corpus/gltf/octa.gltf", "w").write(json.dumps(j))
body = json.dumps(dict(g, buffers=[{"byteLength": len(bin_)}])).encode()
body += b" " * (-len(body) % 4)
b = bin_ + b"\0" * (-len(bin_) % 4)
glb = b"glTF" + struct.pack("<II", 2, 12 + 8 + len(body) + 8 + len(b)) + struct.pack("<I", len(body)) + b"JSON" + body + struct.pack("<I", len(b)) + b"BIN\0" + b
open("corpus/gltf/octa.glb", "wb").write(glb)
PY
printf '[render]\nwidth = 12\nheight = 8\n[[light]]\nkind = "point"\nposition = [1.0, 1.0, 3.0]\nintensity = [1.0, 1.0, 1.0]\n[[object]]\nshape = "icosphere"\n[object.material]\nkd = [0.5, 0.5, 0.5]\n' > corpus/image/s.toml
../target/release/refshade render corpus/image/s.toml -o corpus/image/s.png --exr corpus/image/s.exr --aov corpus/image/aov 2>/dev/null
mv corpus/image/aov/*.exr corpus/image/ && rmdir corpus/image/aov
# the other formats `compare` reads, written here (refshade writes neither): a 4×3 PFM
# (little-endian, bottom row first) and a 4×3 Radiance HDR (flat RGBE scanlines)
python3 - <<'PY'
import struct
px = [(x / 4, y / 3, 0.5) for y in range(3) for x in range(4)]
open("corpus/image/p.pfm", "wb").write(b"PF\n4 3\n-1.0\n" + b"".join(struct.pack("<3f", *p) for p in px))
def rgbe(c):
    import math
    m = max(c)
    if m < 1e-32: return bytes(4)
    e = math.frexp(m)[1]
    return bytes([int(v / 2 ** e * 256) for v in c] + [e + 128])
open("corpus/image/h.hdr", "wb").write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 3 +X 4\n" + b"".join(rgbe(p) for p in px))
PY
# a reference set's manifest and a ratcheted tolerance file of the same scene: the text
# parsers the image target also feeds
tmp=$(mktemp -d)
cp corpus/image/s.toml "$tmp/s.toml"
../target/release/refshade references "$tmp/s.toml" -o "$tmp/refs" >/dev/null 2>&1
mkdir -p "$tmp/renders" && cp "$tmp/refs/s/reference.exr" "$tmp/renders/s.exr"
../target/release/refshade verify "$tmp/renders" "$tmp/refs" --write-tolerances "$tmp/tolerances.toml" >/dev/null 2>&1 || true
cp "$tmp/refs/manifest.json" corpus/image/manifest.json
cp "$tmp/tolerances.toml" corpus/image/tolerances.toml
rm -rf "$tmp" corpus/image/s.toml
ls corpus/gltf | wc -l; ls corpus/image | wc -l
