#!/usr/bin/env bash
# The labelled population study behind tasks/shoe/reactions.json (issue 12): every planner profile
# meets every simulated person's profile (6 x 6 pairs), EPISODES episodes each on seeds disjoint from
# every experiment's (1 000 000 + 100 k + i), so the robot runs every speed announced and unannounced
# with every kind of person, as in a user study where people state their preferences. The logs go to
# DIR/out/; `tandem calibrate --reactions DIR/out/*.jsonl -o reactions.json` fits the table.
#
# usage: scripts/reaction-study.sh DIR [EPISODES] [TANDEM]   (defaults: 8, target/release/tandem)
set -euo pipefail
dir=${1:?usage: scripts/reaction-study.sh DIR [EPISODES] [TANDEM]}
episodes=${2:-8}
tandem=$(realpath "${3:-target/release/tandem}")
mkdir -p "$dir"
cd "$dir"
k=0
for planner in slow medium quick; do for pv in informative non-informative; do
  for user in slow medium quick; do for uv in informative non-informative; do
    seed=$((1000000 + 100 * k))
    # Exit code 1 is the run's verdict (an episode not fitted): part of the study.
    rc=0
    "$tandem" run --quiet --user "$planner,$pv" --true-user "$user,$uv" \
      --episodes "$episodes" --seed "$seed" > /dev/null || rc=$?
    if [ "$rc" -gt 1 ]; then exit "$rc"; fi
    k=$((k + 1))
  done; done
done; done
echo "$k pairs, $episodes episodes each: logs in $dir/out/"
