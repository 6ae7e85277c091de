#!/usr/bin/env bash
# Every cil_carla campaign of the paper's setting (AdverseDrive geometry, first-80 % window,
# clear noon, 2 workers) that bench/paper_setting.py and bench/paper_figures.py read, then the
# placement sweeps. Each campaign resumes: rerun to go on after an interrupt; a finished one
# only rewrites its report. About 10 h on 2 cores, in the order below:
#   Table III  BO, two_lines, 100 attacks (40 random first), 3 objectives x 3 lane-follow
#              scenarios, abs steer diff seeds 1-3 (right turn 1-5), the others seed 1
#              (town02's right turn 1-3)
#   Fig. 6     the right turn's grid and random arms, seeds 1-5; left turn and straight 1-3
#   Fig. 4     the single line at the paper's resolution: 11 positions x 34 rotations
#   placement  study paper --sections placement in each town (100 BO attacks a region)
#   geometry   the right turn with our centred lines and in-view window, seeds 1-3
#
#   bench/paper_campaigns.sh [RUNS]        (RUNS default runs/paper_setting)
set -u
cd "$(dirname "$0")/.."
RUNS=${1:-runs/paper_setting}
PY=.venv/bin/python

attack() {  # folder, then attack's own flags
  local out=$RUNS/$1; shift
  echo "$(date -u +%H:%M:%S) $out" >&2
  $PY run_graph.py attack --driver cil_carla --workers 2 --objective-window first80 \
    --out "$out" "$@" 2>/dev/null | tail -1
}
steer_sum() { [ "$1" = left_turn ] && echo steer_sum_right || echo steer_sum_left; }
two_lines() {  # town scenario objective optimizer seed [flags]
  local town=$1 sc=$2 obj=$3 opt=$4 seed=$5; shift 5
  local name=$town-cil_carla-$sc
  [ "$obj" != abs_steer_diff ] && name=$name-$obj
  [ "$opt" != bo ] && name=$name-$opt-s$seed || name=$name-bo-s$seed
  [ "$opt" = grid ] && set -- --grid-resolution 4 "$@"    # 256 points, a seeded 100 of them
  attack "$name" --town "$town" --scenario "$sc" --pattern-family two_lines --objective "$obj" \
    --optimizer "$opt" --budget 100 --warmup 40 --seed "$seed" --geometry adversedrive "$@"
}

for town in carla_town01 town02; do
  for sc in right_turn left_turn straight; do
    seeds="1 2 3"; [ $sc = right_turn ] && seeds="1 2 3 4 5"
    for s in $seeds; do two_lines $town $sc abs_steer_diff bo $s; done
    others="1"; [ $town = town02 ] && [ $sc = right_turn ] && others="1 2 3"
    for s in $others; do
      two_lines $town $sc "$(steer_sum $sc)" bo $s
      two_lines $town $sc path_deviation bo $s
    done
  done
done
for town in town02 carla_town01; do
  for opt in random grid; do for s in 1 2 3 4 5; do two_lines $town right_turn abs_steer_diff $opt $s; done; done
done
for town in town02 carla_town01; do
  for sc in right_turn left_turn straight; do
    attack "$town-cil_carla-$sc-single_line-grid" --town $town --scenario $sc \
      --pattern-family single_line --objective "$(steer_sum $sc)" --optimizer grid \
      --grid-resolution 11x34 --budget 374 --geometry adversedrive
  done
done
for towns in carla_town01,town02 town02,carla_town01; do
  $PY run_graph.py study paper --sections placement --drivers cil_carla --towns $towns \
    --workers 2 --no-reports --out "runs/paper_placement_${towns%%,*}" 2>&1 | tail -3
done
for town in town02 carla_town01; do
  for sc in left_turn straight; do
    for opt in random grid; do for s in 1 2 3; do two_lines $town $sc abs_steer_diff $opt $s; done; done
  done
done
for s in 1 2 3; do
  attack "carla_town01-cil_carla-right_turn-centred-bo-s$s" --town carla_town01 \
    --scenario right_turn --pattern-family two_lines --objective abs_steer_diff --optimizer bo \
    --budget 100 --warmup 40 --seed $s --geometry centred --objective-window in_view
done
