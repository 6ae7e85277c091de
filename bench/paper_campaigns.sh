#!/usr/bin/env bash
# The campaigns of the paper's setting (AdverseDrive geometry, first-80 % window, clear noon,
# 2 workers) that bench/paper_setting.py and bench/paper_figures.py read, for one driver
# (default cil_carla, about 10 h on 2 cores for every section). Each campaign resumes: rerun
# to go on after an interrupt; a finished one only rewrites its report. Sections, in order:
#   table3     BO, two_lines, 100 attacks (40 random first), abs steer diff on the 3
#              lane-follow scenarios, seeds 1-3 (right turn 1-5), in carla_town01 and town02
#   objectives Table III's other two objectives, seed 1 (town02's right turn 1-3)
#   fig6       the right turn's grid and random arms, seeds 1-5
#   fig4       the single line at the paper's resolution: 11 positions x 34 rotations
#   placement  study paper --sections placement in each town (100 BO attacks a region)
#   fig6_lane  the left turn's and the straight's grid and random arms, seeds 1-3
#   geometry   Town01's right turn with our centred lines and in-view window, seeds 1-3
#   transfer   (named only) each table3 campaign's TOP_K (default 5) strongest successes re-run
#              closed loop against the driver TO (bench/il_vs_rl.py reads RUNS/transfer)
#
#   bench/paper_campaigns.sh [RUNS [DRIVER [SECTION ...]]]
#   (RUNS default runs/paper_setting; no section: all; TOWNS="carla_town01" for one town,
#   SCENARIOS="right_turn" for one lane-follow scenario in table3, objectives and fig4)
set -u
cd "$(dirname "$0")/.."
RUNS=${1:-runs/paper_setting}
DRIVER=${2:-cil_carla}
shift $(( $# > 2 ? 2 : $# ))
SECTIONS=${*:-table3 objectives fig6 fig4 placement fig6_lane geometry}
TOWNS=${TOWNS:-carla_town01 town02}
SCENARIOS=${SCENARIOS:-right_turn left_turn straight}
PY=.venv/bin/python

attack() {  # folder, then attack's own flags
  local out=$RUNS/$1; shift
  echo "$(date -u +%H:%M:%S) $out" >&2
  $PY run_graph.py attack --driver "$DRIVER" --workers 2 --objective-window first80 \
    --out "$out" "$@" 2>/dev/null | tail -1
}
steer_sum() { [ "$1" = left_turn ] && echo steer_sum_right || echo steer_sum_left; }
two_lines() {  # town scenario objective optimizer seed [flags]
  local town=$1 sc=$2 obj=$3 opt=$4 seed=$5; shift 5
  local name=$town-$DRIVER-$sc
  [ "$obj" != abs_steer_diff ] && name=$name-$obj
  [ "$opt" != bo ] && name=$name-$opt-s$seed || name=$name-bo-s$seed
  [ "$opt" = grid ] && set -- --grid-resolution 4 "$@"    # 256 points, a seeded 100 of them
  attack "$name" --town "$town" --scenario "$sc" --pattern-family two_lines --objective "$obj" \
    --optimizer "$opt" --budget 100 --warmup 40 --seed "$seed" --geometry adversedrive "$@"
}
arms() {  # scenario seeds: the grid and random arms of each town
  local sc=$1; shift
  for town in $TOWNS; do
    for opt in random grid; do for s in "$@"; do two_lines $town $sc abs_steer_diff $opt $s; done; done
  done
}

for section in $SECTIONS; do case $section in
table3)
  for town in $TOWNS; do for sc in $SCENARIOS; do
    seeds="1 2 3"; [ $sc = right_turn ] && seeds="1 2 3 4 5"
    for s in $seeds; do two_lines $town $sc abs_steer_diff bo $s; done
  done; done ;;
objectives)
  for town in $TOWNS; do for sc in $SCENARIOS; do
    others="1"; [ $town = town02 ] && [ $sc = right_turn ] && others="1 2 3"
    for s in $others; do
      two_lines $town $sc "$(steer_sum $sc)" bo $s
      two_lines $town $sc path_deviation bo $s
    done
  done; done ;;
fig6) arms right_turn 1 2 3 4 5 ;;
fig4)
  for town in $TOWNS; do for sc in $SCENARIOS; do
    attack "$town-$DRIVER-$sc-single_line-grid" --town $town --scenario $sc \
      --pattern-family single_line --objective "$(steer_sum $sc)" --optimizer grid \
      --grid-resolution 11x34 --budget 374 --geometry adversedrive
  done; done ;;
placement)
  suffix=""; [ "$DRIVER" != cil_carla ] && suffix="_$DRIVER"    # a study folder is one driver's
  for town in $TOWNS; do
    others=$(echo carla_town01 town02 | tr ' ' '\n' | grep -vx "$town" | head -1)
    $PY run_graph.py study paper --sections placement --drivers "$DRIVER" --towns "$town,$others" \
      --workers 2 --no-reports --out "runs/paper_placement_$town$suffix" 2>&1 | tail -3
  done ;;
fig6_lane) arms left_turn 1 2 3; arms straight 1 2 3 ;;
geometry)
  for s in 1 2 3; do
    attack "carla_town01-$DRIVER-right_turn-centred-bo-s$s" --town carla_town01 \
      --scenario right_turn --pattern-family two_lines --objective abs_steer_diff --optimizer bo \
      --budget 100 --warmup 40 --seed $s --geometry centred --objective-window in_view
  done ;;
transfer)
  [ -n "${TO:-}" ] || { echo "paper_campaigns.sh: transfer needs TO=DRIVER" >&2; exit 2; }
  for town in $TOWNS; do for sc in $SCENARIOS; do for src in "$RUNS/$town-$DRIVER-$sc"-bo-s*; do
    out=$RUNS/transfer/$(basename "$src")-to-$TO
    [ -f "$src/campaign.sqlite" ] && [ ! -f "$out/DONE" ] || continue
    echo "$(date -u +%H:%M:%S) $out" >&2
    $PY run_graph.py rerun "$src" --driver "$TO" --successes --top-k "${TOP_K:-5}" \
      --out "$out" 2>&1 | tail -1
    [ "${PIPESTATUS[0]}" = 0 ] && touch "$out/DONE"
  done; done; done ;;
*) echo "paper_campaigns.sh: no section '$section' (table3 objectives fig6 fig4 placement fig6_lane geometry transfer)" >&2; exit 2 ;;
esac; done
