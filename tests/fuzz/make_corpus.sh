#!/usr/bin/env bash
# Builds the seed corpora of the libFuzzer harnesses in OUT/<fuzzer>/ (docs/reliability.md):
#   tests/fuzz/make_corpus.sh OUT
# Sources: the hand-written seeds in tests/fuzz/seeds/, the project's datasets (scenes,
# sequences, camera YAMLs) and small OBJ/STL/PLY/OFF/glTF/GLB files and images of Debian's
# assimp-testmodels (/usr/share/assimp/models). import_fuzzer inputs start with one byte
# that picks the file extension (see import_fuzzer.cpp), so each model is prefixed with it.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${1:?usage: make_corpus.sh OUT}"
models="${ASSIMP_MODELS:-/usr/share/assimp/models}"
mkdir -p "$out"/{json,camera_yaml,image,import,scene,sequence}

cp "$here"/seeds/json/* "$out/json/"
cp "$here"/seeds/camera_yaml/* "$out/camera_yaml/"
cp "$here"/seeds/image/* "$out/image/"
cp "$here"/seeds/scene/* "$out/scene/"
n=0
while IFS= read -r -d '' f; do
  n=$((n + 1))
  cp "$f" "$out/json/dataset_$n.json"
  case "$f" in
    *scene*) cp "$f" "$out/scene/dataset_$n.json" ;;
    *) cp "$f" "$out/sequence/dataset_$n.json" ;;
  esac
done < <(find "$root/datasets" -name '*.json' -size -256k -print0 2>/dev/null)
while IFS= read -r -d '' f; do
  n=$((n + 1))
  cp "$f" "$out/camera_yaml/dataset_$n.yaml"
done < <(find "$root/datasets" \( -name '*.yaml' -o -name '*.yml' \) -size -64k -print0 2>/dev/null)

if [ -d "$models" ]; then
  # Images: the small textures of the test models (PNG, JPEG, BMP, TGA).
  while IFS= read -r -d '' f; do
    n=$((n + 1))
    cp "$f" "$out/image/assimp_$n.${f##*.}"
  done < <(find "$models" \( -iname '*.png' -o -iname '*.jpg' -o -iname '*.bmp' -o -iname '*.tga' \) \
             -size -16k -print0 | sort -z | head -z -n 12)
  # Models: the extension byte is the index into kExtensions of import_fuzzer.cpp.
  add_model() {  # file, index
    n=$((n + 1))
    { printf "\\x$(printf %02x "$2")"; cat "$1"; } > "$out/import/${n}_$(basename "$1")"
  }
  for f in OBJ/box.obj OBJ/testline.obj OBJ/point_cloud.obj OBJ/number_formats.obj \
           OBJ/box_without_lineending.obj OBJ/concave_polygon.obj OBJ/cube_with_vertexcolors.obj; do
    [ -f "$models/$f" ] && add_model "$models/$f" 0
  done
  for f in STL/triangle.stl STL/triangle_with_two_solids.stl STL/sphereWithHole.stl; do
    [ -f "$models/$f" ] && add_model "$models/$f" 1
  done
  for f in PLY/cube.ply PLY/cube_binary.ply PLY/points.ply PLY/issue623.ply; do
    [ -f "$models/$f" ] && add_model "$models/$f" 2
  done
  for f in OFF/Cube.off OFF/invalid.off; do
    [ -f "$models/$f" ] && add_model "$models/$f" 3
  done
  for f in glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf glTF2/TestNoRootNode/NoScene.gltf; do
    [ -f "$models/$f" ] && add_model "$models/$f" 4
  done
  for f in glTF2/BoxTextured-glTF-Binary/BoxTextured.glb glTF2/BoxBadNormals-glTF-Binary/BoxBadNormals.glb; do
    [ -f "$models/$f" ] && add_model "$models/$f" 5
  done
  # The package's invalid/ files that verge's formats cover (OutOfMemory.off asks for 1.3
  # billion vertices: the child's memory limit must stop it).
  for f in invalid/empty.obj invalid/malformed.obj invalid/malformed2.obj; do
    [ -f "$models/$f" ] && add_model "$models/$f" 0
  done
  for f in invalid/empty.ply; do [ -f "$models/$f" ] && add_model "$models/$f" 2; done
  for f in invalid/empty.off invalid/OutOfMemory.off; do
    [ -f "$models/$f" ] && add_model "$models/$f" 3
  done
fi
# A small piece of the project's own mockup (its first 200 lines: a partial OBJ).
if [ -f "$root/datasets/mockup/mockup.obj" ]; then
  { printf '\x00'; head -n 200 "$root/datasets/mockup/mockup.obj"; } > "$out/import/mockup_head.obj"
fi
for d in "$out"/*; do echo "corpus $(basename "$d"): $(ls "$d" | wc -l) files"; done
