#!/usr/bin/env bash
# The main job: set up, design the Q-filters, run the paper's experiments (Figs. 9-11, both
# filters, disturbance at the link side and at the motor side, plus one run that swaps
# binomial -> optimal on the running controller), record each as an MCAP bag, analyse.
#
# Usage: scripts/run_paper_experiments.sh [OUT_DIR]     (default results/)
# Environment: RATE (control/simulation rate [Hz], default 1000.0),
#              REALTIME=1 (wall-clock timing instead of lockstep).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="${1:-$root/results}"
rate="${RATE:-1000.0}"
timing=(); [ "${REALTIME:-0}" = 1 ] && timing=(--realtime)
t_start=$(date +%s)

echo "== 1/4 set-up"
"$here/setup_env.sh"
# shellcheck source=env.sh
. "$here/env.sh"
echo "   ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery $ROS_AUTOMATIC_DISCOVERY_RANGE"
mkdir -p "$out"
bags="$out/bags"; rm -rf "$bags"; mkdir -p "$bags"

echo "== 2/4 Q-filter design (paper weights (21)-(24), structure n=3, k=1, q=2)"
spec="$(python -c 'from ament_index_python.packages import get_package_share_directory as g
print(g("dob_tools"))')/config/design/paper_design.yaml"
"$here/ros_run.sh" dob_tools design_qfilter "$spec" --out-dir "$out/design" --quiet \
  > "$out/design.log" 2>&1 || true
grep -E '^(joint|  \(|  gamma|  cond|  Q)' "$out/design.log" | head -n 40 || true
echo "   certificate: $out/design/certificate.txt, params: $out/design/dob_params.yaml"

echo "== 3/4 experiments (lockstep unless REALTIME=1, ${rate} Hz), bags in $bags"
# a ROS domain of its own per experiment: with LOCALHOST discovery Fast DDS finds same-host
# participants only among participant ids 0..3, so no run may inherit the previous one's
base_domain=$ROS_DOMAIN_ID
run() {
  ROS_DOMAIN_ID=$(( (base_domain + n) % 200 + 1 )) \
    "$here/run_experiment.sh" --out "$bags" --rate "$rate" "${timing[@]}" "$@"
}
n=0; total=11
step() { n=$((n + 1)); echo "   [$n/$total] $1"; }
for prof in binomial optimal; do
  step "Fig. 9  sinusoidal reference, $prof"
  run --name "fig9_$prof" --figure fig9 --profile "$prof" --reference sine --duration 20.0
done
for side in link motor; do
  for prof in binomial optimal; do
    step "Fig. 10 sinusoidal disturbance at the $side side, $prof"
    run --name "fig10_${side}_$prof" --figure fig10 --profile "$prof" --reference hold \
      --disturbance sine --side "$side" --duration 30.0
    step "Fig. 11 step disturbance at the $side side, $prof"
    run --name "fig11_${side}_$prof" --figure fig11 --profile "$prof" --reference hold \
      --disturbance step --side "$side" --step-time 3.0 --duration 8.0
  done
done
step "swap binomial -> optimal at t = 20 s on the running controller (Fig. 10, motor side)"
run --name swap_binomial_to_optimal --figure swap --profile binomial --reference hold \
  --disturbance sine --side motor --duration 40.0 --swap-at 20.0 --swap-to optimal

echo "== 4/4 analysis"
"$here/ros_run.sh" dob_tools analyse_experiments "$bags" --out "$out/report"
echo
echo "report: $out/report/report.md (figures beside it), numbers: $out/report/results.json"
echo "bags:   $bags (ros2 bag info / Foxglove / rosbags open them)"
echo "done in $(( $(date +%s) - t_start )) s"
