#!/bin/sh
# Reproduces the shipped segmenter (models/segmenter: the learned semantic
# column of `hlpo eval --semantic learned` and `hlpo pipeline`) byte for
# byte: the 30 training buildings of seeds 2020-2049 as truth meshes
# (table1_data, as train.sh makes them) and freshly reconstructed
# (bench/reconstructed_data.sh: virtualscan -> scan2scene build ->
# mklandmarks auto -> mkepisodes, with the statistic of buildings
# 1000-1059), the validation buildings it is scored on after every epoch
# (truth 2014-2015, reconstructed 2012-2013), then `hlpo train segmenter`
# (seed 0, 8 epochs), then the run folder's config.json, model.bpk,
# curves.png and scores.json copied into OUT and SHA256SUMS rewritten.
# None of these buildings is one of Table 1's held-out buildings (1-5).
#   sh models/train_segmenter.sh [WORK] [OUT]
# WORK (default /tmp/hlpo-models, shared with train.sh) keeps the
# buildings and the run; OUT defaults to this folder: afterwards
# `git status models/` shows nothing when the bytes match. About 45 min
# on 2 cores (the reconstructions ~20, the training ~20).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
work=${1:-/tmp/hlpo-models}
out=${2:-$here}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$here/../target}
(cd "$here/.." && cargo build --release -q --workspace --bins && cargo build --release -q -p hlpo --example table1_data)
bin=$CARGO_TARGET_DIR/release
[ -f "$work/train30/ds/train/train.json.gz" ] || "$bin/examples/table1_data" "$work/train30" 30 40 2020 train
# table1_data writes the statistic of buildings 1000-1059 beside its split.
stats=$work/train30/room_stats.json
[ -f "$work/rectrain/ds/train/train.json.gz" ] ||
  sh "$here/../bench/reconstructed_data.sh" "$work/rectrain" 2020 30 40 train "$stats" > /dev/null
# The validation buildings; their statistic (valtruth's) is the same bytes
# as $stats, both table1_data's.
sh "$here/../bench/validation_data.sh" "$work"
run=$work/runs/segmenter
[ -f "$run/model.bpk" ] ||
  "$bin/hlpo" train segmenter --dataset "$work/train30/ds" --dataset "$work/rectrain/ds" --split train \
    --held-out "$work/valtruth/ds" --held-out "$work/valrec/ds" --seed 0 --out "$run"
mkdir -p "$out/segmenter"
for f in config.json model.bpk curves.png scores.json; do
  cp "$run/$f" "$out/segmenter/$f"
done
sh "$here/sha256sums.sh" "$out"
echo "shipped segmenter written to $out/segmenter (SHA256SUMS)"
