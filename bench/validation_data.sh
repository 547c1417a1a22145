#!/bin/sh
# The validation buildings (issues 22 and 25): truth meshes of virtual
# seeds 2014-2015 (table1_data, 24 episodes each, split val, with the
# statistic of buildings 1000-1059 beside them) and freshly reconstructed
# seeds 2012-2013 (bench/reconstructed_data.sh with that statistic); no
# training or test building. Needs the release binaries built.
#   sh bench/validation_data.sh OUT    -> OUT/valtruth, OUT/valrec
set -eu
[ $# -eq 1 ] || { echo "usage: $0 OUT" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
out=$1
bin=${CARGO_TARGET_DIR:-target}/release
[ -f "$out/valtruth/ds/val/val.json.gz" ] || "$bin/examples/table1_data" "$out/valtruth" 2 24 2014 val
[ -f "$out/valrec/ds/val/val.json.gz" ] ||
  sh "$here/reconstructed_data.sh" "$out/valrec" 2012 2 24 val "$out/valtruth/room_stats.json" > /dev/null
