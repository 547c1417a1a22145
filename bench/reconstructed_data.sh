#!/bin/sh
# Freshly reconstructed buildings as an ObjectNav split, the way a user's
# own scans go through the chain (issue 22's second evaluation set): for
# each virtual seed, `virtualscan` (8 rooms, 40 mm like the embedded
# sample) -> `scan2scene build` (objects from the scan's truth boxes, so
# the semantic mesh is labelled) -> `mklandmarks auto --stats STATS` ->
# then one `mkepisodes` over all of them (geodesic 5-30 m, seed 11, like
# Table 1's truth-mesh split). The buildings are the same layouts
# `table1_data` makes from the truth meshes of those seeds.
#   sh bench/reconstructed_data.sh OUT FIRST_SEED SCENES EPISODES_PER_SCENE SPLIT STATS
# Writes OUT/house<seed>/ (scene folders) and OUT/ds/<SPLIT>/ (the
# dataset; its scene_ids resolve against OUT). A building already built
# (and its landmarks) is kept: a new OUT for another statistic.
set -eu
[ $# -eq 6 ] || { echo "usage: $0 OUT FIRST_SEED SCENES EPISODES_PER_SCENE SPLIT STATS" >&2; exit 2; }
out=$1 first=$2 scenes=$3 per_scene=$4 split=$5 stats=$6
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
bin=$CARGO_TARGET_DIR/release
for tool in virtualscan scan2scene mklandmarks mkepisodes; do
  [ -x "$bin/$tool" ] || { echo "$bin/$tool: not built (cargo build --release --workspace --bins)" >&2; exit 1; }
done
last=$((first + scenes - 1))
# Same guard as table1_data: never a building the statistic was made from.
if [ "$first" -le 1059 ] && [ "$last" -ge 1000 ]; then
  echo "seeds $first-$last overlap the statistic's buildings 1000-1059" >&2
  exit 1
fi
mkdir -p "$out/scans"
folders=
for seed in $(seq "$first" "$last"); do
  house=$out/house$seed
  if [ ! -f "$house/scene.json" ]; then
    # (The truth's visible points are not used here: a low density, the
    # scans are the same.)
    "$bin/virtualscan" --seed "$seed" --rooms 8 --resolution 40 --truth-density 50 --no-ptx \
      --out "$out/scans/$seed" > /dev/null
    "$bin/scan2scene" build "$out/scans/$seed/scans.e57" --objects "$out/scans/$seed/truth/objects.json" \
      --name "house$seed" --out "$house" > /dev/null
  fi
  [ -f "$house/landmarks.json" ] || "$bin/mklandmarks" auto "$house" --stats "$stats" > /dev/null
  folders="$folders $house"
done
# shellcheck disable=SC2086 # one argument per folder
"$bin/mkepisodes" $folders --out "$out/ds" --splits "$split=1" --episodes-per-scene "$per_scene" \
  --min-geodesic 5 --max-geodesic 30 --seed 11 --json
