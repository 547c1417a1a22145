#!/bin/sh
# Object proposals (issue 24) on freshly reconstructed virtual buildings:
# virtualscan → scan2scene build (no --objects: the mesh alone) →
# propose, against each building's truth objects. Prints recall of the truth
# objects with a plan footprint ≥ 0.25 m² at plan IoU ≥ 0.3, precision, and
# recall per category; then the same on the truth meshes of seeds 1–24.
#   sh bench/proposals.sh OUT ["101 102 103 104 105 106"]
set -eu
out=$1
seeds=${2:-"101 102 103 104 105 106"}
target=${CARGO_TARGET_DIR:-target}
cargo build --release --quiet -p scans --bin virtualscan -p mesh --bin scan2scene -p landmarks --example proposal_quality
pairs=""
for s in $seeds; do
    rooms=$((6 + s % 5))
    if [ ! -f "$out/b$s/scene/scene.json" ]; then
        "$target/release/virtualscan" --seed "$s" --rooms "$rooms" --resolution 40 --no-ptx --out "$out/b$s" > /dev/null
        "$target/release/scan2scene" build "$out/b$s/scans.e57" --out "$out/b$s/scene" > /dev/null
    fi
    pairs="$pairs $out/b$s/scene $out/b$s/truth"
done
echo "== reconstructed (seeds $seeds, 40 mm)"
# shellcheck disable=SC2086
"$target/release/examples/proposal_quality" $pairs
echo "== truth meshes (seeds 1-24)"
"$target/release/examples/proposal_quality" | tail -n 18
