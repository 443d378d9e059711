#!/usr/bin/env bash
# Writes object descriptions (docs/object-description.md) for ten real scanned
# and modelled household objects of ../shared/assets (YCB, bullet3; licences in
# ../shared/assets/ASSETS.md) into DIR, their mesh paths pointing at the assets
# (nothing is copied). Sizes and scales from the assets' own URDFs; masses
# real-world. By default every symmetry is "none" (strict: the textures
# break the shapes' symmetries, however faintly); --symmetric declares what
# a reviewer looking at the objects would grant: the four fruits any
# rotation about their centre (their skins are nearly uniform), the paper
# cup any turn about its axis (plain, no handle).
#
# usage: bench/trials/scanned_objects.sh DIR [--symmetric] [--library DB SET [--varied-poses]]
#   prints the description paths; then, e.g.
#   build/bench/trials/bench_fresh_scenes --set files $(sed 's/^/--object-file /' DIR/list)
# --library DB SET: as a researcher brings them, each object as its own folder
#   (DIR/lib/NAME: the asset's files copied beside a description with relative
#   paths, outside the source tree) uploaded into the object library of DB with
#   `grasplab objects add`, and an object set SET of the ten (`objects set-add`,
#   --varied-poses: the set asks for varied resting poses). GRASPLAB_BIN names
#   the binary (default build/server/grasplab). Then:
#   grasplab learn generate --db DB --object-set SET; grasplab learn evaluate --db DB --object-set SET
set -euo pipefail
out=${1:?usage: scanned_objects.sh DIR [--symmetric] [--library DB SET [--varied-poses]]}
shift
sym="" library_db="" library_set="" varied=""
while (($#)); do
  case $1 in
    --symmetric) sym=--symmetric ;;
    --library) library_db=${2:?--library DB SET}; library_set=${3:?--library DB SET}; shift 2 ;;
    --varied-poses) varied=--varied-poses ;;
    *) echo "scanned_objects.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
assets=$(cd "$(dirname "$0")/../../.." && pwd)/shared/assets/objects
if [ ! -d "$assets" ]; then
  echo "no ../shared/assets beside the source tree: nothing to describe" >&2
  exit 1
fi
mkdir -p "$out"
: > "$out/list"
describe() {  # name label visual collision mass [extra json]
  local f="$out/$1.json"
  printf '{"name": "%s", "label": "%s", "visual": "%s", "collision": "%s", "mass": %s%s}\n' \
    "$1" "$2" "$assets/$3" "$assets/$4" "$5" "${6:+, $6}" > "$f"
  echo "$f" >> "$out/list"
}
ball() {  # the symmetry of a fruit of height H metres (centre at H / 2)
  [ "$sym" = --symmetric ] && echo "\"symmetry\": {\"kind\": \"full\", \"centre\": [0, 0, $1]}"
  return 0
}
describe ycb_lemon lemon ycb_lemon/textured.obj ycb_lemon/collision.obj 0.05 "$(ball 0.0265)"
describe ycb_orange orange ycb_orange/textured.obj ycb_orange/collision.obj 0.14 "$(ball 0.0355)"
describe ycb_peach peach ycb_peach/textured.obj ycb_peach/collision.obj 0.10 "$(ball 0.0295)"
describe ycb_plum plum ycb_plum/textured.obj ycb_plum/collision.obj 0.05 "$(ball 0.0265)"
describe ycb_banana banana ycb_banana/textured_simple_reoriented.obj ycb_banana/collision_vhacd.obj 0.12
describe ycb_scissors scissors ycb_scissors/textured_simple_reoriented.obj ycb_scissors/collision_vhacd.obj 0.08
describe bullet_duck "rubber duck" bullet_duck/duck.obj bullet_duck/duck_vhacd.obj 0.10 '"scale": 0.05, "up_axis": "y"'
describe bullet_mug "red mug" bullet_mug/mug.obj bullet_mug/mug_col.obj 0.30 '"color": [255, 51, 51]'
cup='"scale": 0.5'
[ "$sym" = --symmetric ] && cup+=', "symmetry": "vertical"'
describe bullet_cup "paper cup" bullet_cup/Cup/textured-0008192.obj bullet_cup/Cup/cup_vhacd.obj 0.10 "$cup"
describe bullet_jenga "wooden block" bullet_jenga/jenga.obj bullet_jenga/jenga.obj 0.05 '"scale": [0.15, 0.05, 0.03]'
if [[ -z "$library_db" ]]; then
  cat "$out/list"
  exit 0
fi
# the library: one folder per object, its asset files copied beside it
bin=${GRASPLAB_BIN:-$(cd "$(dirname "$0")/../.." && pwd)/build/server/grasplab}
names=()
while read -r f; do
  name=$(basename "$f" .json)
  visual=$(sed -n 's/.*"visual": "\([^"]*\)".*/\1/p' "$f")
  src=${visual#"$assets"/}
  src=$assets/${src%%/*}  # the asset's own folder
  dest=$out/lib/$name
  rm -rf "$dest"
  mkdir -p "$dest"
  cp -R "$src"/. "$dest"/
  sed "s#$src/##g" "$f" > "$dest/$name.json"
  "$bin" objects add --db "$library_db" "$dest/$name.json" >/dev/null
  names+=("$name")
done < "$out/list"
"$bin" objects set-add --db "$library_db" "$library_set" "${names[@]}" $varied
