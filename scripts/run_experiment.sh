#!/usr/bin/env bash
# Run ONE closed-loop experiment as real processes and record it as an MCAP bag:
#   recorder_node (dob_tools) + controller_node (dob_controller) + sim_node (flexible_arm_sim)
# each started with scripts/ros_run.sh (`ros2 run` when available, else the installed
# executable), all with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and this run's ROS_DOMAIN_ID.
#
# Usage: scripts/run_experiment.sh --name NAME --out DIR [options]
#   --profile P            Q-filter profile at start (binomial | optimal | ...), default optimal
#   --controller-params F  controller --params-file (default the paper's config/paper_dob.yaml)
#   --reference sine|hold  sine: Fig. 9 (1 rad, 0.4 rad/s); hold: q = 0      (default sine)
#   --disturbance none|sine|step   sine: Fig. 10 (1 N m, 0.5 rad/s); step: Fig. 11 (1 N m)
#   --side link|motor      where the disturbance enters (default link)
#   --step-time T          step instant [s] (default 20.0, as in the paper)
#   --duration T           simulated seconds (default 25.0)
#   --rate HZ              control and simulation rate (default 1000.0)
#   --realtime             wall-clock timing instead of lockstep
#   --swap-at T --swap-to P   switch the running controller to profile P at simulated time T
#   --figure F             label for the analysis (fig9 | fig10 | fig11 | swap)
# Writes DIR/NAME/ (the bag: metadata.yaml + NAME_0.mcap), DIR/NAME.json (what was run, for
# the analysis) and DIR/NAME.log (process logs).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=lib/ros_env.sh
. "$here/lib/ros_env.sh"
dob_activate

name=""; out=""; profile=optimal; reference=sine; disturbance=none; side=link
step_time=20.0; duration=25.0; rate=1000.0; mode=lockstep; swap_at=""; swap_to=""; figure=""
cparams="$(python -c 'from ament_index_python.packages import get_package_share_directory as g
print(g("dob_controller"))')/config/paper_dob.yaml"
while [ $# -gt 0 ]; do
  case "$1" in
    --name) name=$2; shift ;;
    --out) out=$2; shift ;;
    --profile) profile=$2; shift ;;
    --controller-params) cparams=$2; shift ;;
    --reference) reference=$2; shift ;;
    --disturbance) disturbance=$2; shift ;;
    --side) side=$2; shift ;;
    --step-time) step_time=$2; shift ;;
    --duration) duration=$2; shift ;;
    --rate) rate=$2; shift ;;
    --realtime) mode=realtime ;;
    --swap-at) swap_at=$2; shift ;;
    --swap-to) swap_to=$2; shift ;;
    --figure) figure=$2; shift ;;
    *) echo "run_experiment: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
[ -n "$name" ] && [ -n "$out" ] || { echo "usage: $0 --name NAME --out DIR [...]" >&2; exit 2; }
mkdir -p "$out"
bag="$out/$name"; log="$out/$name.log"
rm -rf "$bag"; : > "$log"

sim_args=(-p "timing_mode:=$mode" -p "rate_hz:=$rate" -p "max_duration:=$duration"
          -p exit_at_end:=true -p start_delay:=2.0 -p lockstep_timeout:=5.0
          -p "disturbance.side:=$side")
case "$disturbance" in
  none) ;;
  sine) sim_args+=(-p 'disturbance.joint:=[0, 1]' -p 'disturbance.type:=[sinusoid, sinusoid]'
                   -p 'disturbance.amplitude:=[1.0, 1.0]' -p 'disturbance.frequency:=[0.5, 0.5]'
                   -p 'disturbance.t0:=[0.0, 0.0]' -p 'disturbance.phase:=[0.0, 0.0]') ;;
  step) sim_args+=(-p 'disturbance.joint:=[0, 1]' -p 'disturbance.type:=[step, step]'
                   -p 'disturbance.amplitude:=[1.0, 1.0]' -p "disturbance.t0:=[$step_time, $step_time]"
                   -p 'disturbance.frequency:=[0.0, 0.0]' -p 'disturbance.phase:=[0.0, 0.0]') ;;
  *) echo "run_experiment: --disturbance none|sine|step" >&2; exit 2 ;;
esac
ctl_args=(--params-file "$cparams" -p "active_profile:=$profile" -p "rate_hz:=$rate"
          -p use_sim_time:=true)
if [ "$reference" = hold ]; then
  for j in joint1 joint2; do ctl_args+=(-p "$j.reference.type:=hold" -p "$j.reference.offset:=0.0"); done
fi

pids=()
cleanup() {
  # end only the processes this script started, by PID, politely first
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
}
trap cleanup EXIT
trap 'exit 130' INT TERM

"$here/ros_run.sh" dob_tools recorder_node --ros-args -p "output:=$bag" -p use_sim_time:=true \
  >> "$log" 2>&1 &
rec=$!; pids+=("$rec")
"$here/ros_run.sh" dob_controller controller_node --ros-args "${ctl_args[@]}" >> "$log" 2>&1 &
ctl=$!; pids+=("$ctl")
# the recorder must hold the controller's topics before the loop starts (the simulator waits
# start_delay before offering its first state, time enough for its own topics)
for _ in $(seq 600); do
  grep -q 'subscribed to /dob_controller/controller_state' "$log" && break
  kill -0 "$ctl" 2>/dev/null || { echo "controller failed to start, see $log" >&2; exit 1; }
  sleep 0.1
done
"$here/ros_run.sh" flexible_arm_sim sim_node --ros-args "${sim_args[@]}" >> "$log" 2>&1 &
sim=$!; pids+=("$sim")
if [ -n "$swap_at" ]; then
  "$here/ros_run.sh" dob_tools set_profile --profile "$swap_to" --at-time "$swap_at" \
    --timeout 60 >> "$log" 2>&1 &
  pids+=("$!")
fi

# progress: simulated time from the sim's log is not printed per step; poll its liveness
t0=$(date +%s)
while kill -0 "$sim" 2>/dev/null; do
  sleep 1
  if ! kill -0 "$ctl" 2>/dev/null; then echo "controller died, see $log" >&2; exit 1; fi
done
wait "$sim" || { echo "simulator failed, see $log" >&2; exit 1; }
kill -INT "$ctl" 2>/dev/null || true
sleep 0.5
kill -INT "$rec" 2>/dev/null || true
wait "$rec" || { echo "recorder failed, see $log" >&2; exit 1; }
wait "$ctl" || true
python - "$out/$name.json" <<PY
import json, sys
json.dump({'name': '$name', 'figure': '$figure' or None, 'profile': '$profile',
           'side': '$side' if '$disturbance' != 'none' else None,
           'disturbance': '$disturbance', 'reference': '$reference',
           'step_time': float('$step_time'), 'duration': float('$duration'),
           'rate_hz': float('$rate'), 'timing_mode': '$mode',
           'swap_at': float('$swap_at') if '$swap_at' else None, 'swap_to': '$swap_to' or None,
           'controller_params': '$cparams'}, open(sys.argv[1], 'w'), indent=2)
PY
echo "  recorded $bag ($(( $(date +%s) - t0 )) s wall)"
