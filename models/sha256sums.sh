#!/bin/sh
# Writes OUT/SHA256SUMS over every shipped file OUT holds, in one fixed
# order (the skills' files, then the segmenter's): the manifest `hlpo`
# checks before it loads a shipped file. train.sh and train_segmenter.sh
# both end with it, so either leaves the same manifest.
#   sh models/sha256sums.sh OUT
set -eu
cd "$1"
files="cpu-small/*/config.json cpu-small/*/model.bpk cpu-small/*/curves.png"
files="$files cpu-small-map/*/config.json cpu-small-map/*/model.bpk cpu-small-map/*/curves.png"
[ -f segmenter/model.bpk ] &&
  files="$files segmenter/config.json segmenter/model.bpk segmenter/curves.png segmenter/scores.json"
# shellcheck disable=SC2086
sha256sum $files > SHA256SUMS
