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
# usage: bench/trials/scanned_objects.sh DIR [--symmetric]   (prints the description paths)
# then:  build/bench/trials/bench_fresh_scenes --set files $(sed 's/^/--object-file /' DIR/list)
set -euo pipefail
out=${1:?usage: scanned_objects.sh DIR [--symmetric]}
sym=${2:-}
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
cat "$out/list"
