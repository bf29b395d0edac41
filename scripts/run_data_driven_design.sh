#!/usr/bin/env bash
# The data-driven design loop as one command: identification runs (recorded as MCAP
# bags through the experiment runner: src/dob_tools/config/experiments/identification.yaml;
# the id_c* runs, 1 rad/s lines, and the id_fine_* runs at q2 = pi/6, where the margin is
# smallest, 0.25 rad/s lines) -> FRFs -> design spec (identify_joints of the id_c* runs; the
# id_fine_* runs identified apart, for the data certificates) -> design_qfilter --certify (its
# profiles' certificates reported) -> the certified search (certify_search: from the paper's
# binomial pair with the identified nominal model, Q shaped for rejection within the paper's
# noise budget and J_n scaled, certified on the model workspace and checked on the lines of
# both identifications) -> deploy its profile `certified` only when certify passes it on the
# model -> Figs. 10/11 with it beside the paper's filters (config/experiments/data_driven.yaml)
# and the slow mode at 20 kg, q2 = 0: the certified profile beside the paper's optimal pair,
# 120 s after a kick, lockstep (config/experiments/slow_mode.yaml) -> report (Markdown + PNG).
#
# Usage: scripts/run_data_driven_design.sh [OUT_DIR]          (default results_data_driven/)
# Environment: QUICK=1 (2 conditions - 0 kg q2 = pi and 20 kg q2 = pi/2 - instead of 9, no
#              id_fine_* runs, and the Fig. 10/11 runs at the motor side only),
#              JOBS (runs side by side, default: the number of cores),
#              ATTEMPTS (of a run whose bag misses samples, default 3),
#              SCALES (PD gain scales of identify_joints' study of the paper's conditions,
#              comma separated; default 0.5,...,0.025; empty: no study),
#              DOB_DOMAIN_BASE (ROS domain of the first run, default $ROS_DOMAIN_ID, else 100),
#              REUSE_BAGS=1 (keep the identification bags of an earlier call in OUT_DIR and
#              start from step 3).
# Exit status: 0 when the search found a filter that certify passes on the model, and it was
# deployed and run; 1 when a step failed (its reason is printed); 3 when
# the loop ran through but no filter is certified (only the paper's filters ran; the
# certificate tables say why).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="$(mkdir -p "${1:-$root/results_data_driven}" && cd "${1:-$root/results_data_driven}" && pwd)"
opts=(--jobs "${JOBS:-$(nproc)}" --domain-base "${DOB_DOMAIN_BASE:-${ROS_DOMAIN_ID:-100}}")
[ -n "${ATTEMPTS:-}" ] && opts+=(--attempts "$ATTEMPTS")
scales="${SCALES-0.5,0.3,0.2,0.15,0.1,0.07,0.05,0.035,0.025}"
t_start=$(date +%s)

fail() {   # one clear line (and the log's tail), non-zero status
  echo "error: $1" >&2
  if [ -n "${2:-}" ] && [ -f "$2" ]; then tail -n 3 "$2" >&2; fi
  exit 1
}

echo "== 1/7 set-up"
"$here/setup_env.sh"
# shellcheck source=lib/ros_env.sh
. "$here/lib/ros_env.sh"
dob_activate
share=$(dob_share dob_tools)
ctrl_share=$(dob_share dob_controller)
id_file="$share/config/experiments/identification.yaml"
runs_file="$share/config/experiments/data_driven.yaml"
slow_file="$share/config/experiments/slow_mode.yaml"
params="$ctrl_share/config/paper_dob.yaml"
id_bags="$out/identification_bags"; identified="$out/identified"; design="$out/design"
fine="$out/identified_fine"
fig_bags="$out/bags"; report="$out/report"; nominal="$out/nominal_model"
if [ "${REUSE_BAGS:-0}" = 1 ]; then
  rm -rf "$identified" "$fine" "$design" "$nominal" "$fig_bags" "$report"
else
  rm -rf "$id_bags" "$identified" "$fine" "$design" "$nominal" "$fig_bags" "$report"
fi
mkdir -p "$id_bags" "$identified" "$report"

# conditions (c in the run names id_c<c>_<joint> of identification.yaml); identify_joints reads
# each run's payload, posture and excited joint from its sidecar
# the id_fine_* runs (q2 = pi/6 at 0 / 10 / 20 kg, 0.25 rad/s lines) are identified apart: their
# line grid differs; the data certificates take both folders
conds=(0 1 2 3 4 5 6 7 8); masses=(0 1 2)
if [ "${QUICK:-0}" = 1 ]; then conds=(2 7); masses=(); fi
only=(); bags=(); fine_bags=(); data_dirs=("$identified")
for c in "${conds[@]}"; do
  for j in joint1 joint2; do only+=(--only "id_c${c}_$j"); bags+=("$id_bags/id_c${c}_$j"); done
done
for m in "${masses[@]}"; do
  for j in joint1 joint2; do
    only+=(--only "id_fine_m${m}_q0_$j"); fine_bags+=("$id_bags/id_fine_m${m}_q0_$j")
  done
done
[ "${#fine_bags[@]}" -gt 0 ] && data_dirs+=("$fine")

echo "== 2/7 identification runs: $(( ${#bags[@]} + ${#fine_bags[@]} )) runs of $id_file" \
  "(${#conds[@]} conditions, ${#masses[@]} at q2 = pi/6 with 0.25 rad/s lines)"
if [ "${REUSE_BAGS:-0}" = 1 ]; then
  for b in "${bags[@]}" "${fine_bags[@]}"; do
    [ -d "$b" ] && [ -f "$b.json" ] || fail "REUSE_BAGS=1: no bag $b with its sidecar $b.json"
  done
  echo "   reusing $id_bags"
else
  "$here/ros_run.sh" dob_tools run_experiments "$id_file" "${only[@]}" --out "$id_bags" --overwrite \
    "${opts[@]}" || fail "an identification run failed (reasons above, logs in $id_bags/logs)"
fi

echo "== 3/7 identification: FRFs, fits, W_U, E, W_Q -> design spec"
"$here/ros_run.sh" dob_tools identify_joints "${bags[@]}" --certify-scales "$scales" \
  --out "$identified" > "$out/identify.log" 2>&1 \
  || fail "identify_joints failed (see $out/identify.log):" "$out/identify.log"
sed -e 's/^/   /' "$out/identify.log"
if [ "${#fine_bags[@]}" -gt 0 ]; then
  "$here/ros_run.sh" dob_tools identify_joints "${fine_bags[@]}" --out "$fine" \
    > "$out/identify_fine.log" 2>&1 \
    || fail "identify_joints failed on the id_fine_* runs (see $out/identify_fine.log):" \
      "$out/identify_fine.log"
  echo "   id_fine_* runs (q2 = pi/6, 0.25 rad/s lines): $fine"
fi

# certify_profile FILE PROFILE NAME: the model certificate (certify --model, the default
# workspace) of one profile into $certs/NAME.{json,txt}, and its data verdict (certify --data
# on both identifications) into $certs/NAME_data.{json,txt}. Status 0: certified on the
# model; 1: not; any other status of certify ends the script (fail).
certify_profile() {
  local rc=0 rd=0
  "$here/ros_run.sh" dob_tools certify "$1" --profile "$2" --model --json "$certs/$3.json" \
    > "$certs/$3.txt" 2>&1 || rc=$?
  [ "$rc" = 0 ] || [ "$rc" = 1 ] || fail "certify failed on $1 profile $2 (see $certs/$3.txt):" \
    "$certs/$3.txt"
  "$here/ros_run.sh" dob_tools certify "$1" --profile "$2" --data "${data_dirs[@]}" \
    --json "$certs/$3_data.json" > "$certs/$3_data.txt" 2>&1 || rd=$?
  [ "$rd" = 0 ] || [ "$rd" = 1 ] \
    || fail "certify --data failed on $1 profile $2 (see $certs/$3_data.txt):" "$certs/$3_data.txt"
  echo "   $3 on the model: $(tail -n 1 "$certs/$3.txt" | cut -c1-150)"
  echo "   $3 on the data:  $(tail -n 1 "$certs/$3_data.txt" | cut -c1-150)"
  return "$rc"
}

echo "== 4/7 Q-filter design: the designer's profiles, then the certified search"
certs="$out/certificates"; searched="$out/design_searched"
rm -rf "$certs" "$searched"; mkdir -p "$certs" "$searched" "$nominal"
deployed=""; cert_args=()
rc=0
"$here/ros_run.sh" dob_tools design_qfilter "$identified/identified_design.yaml" \
  --out-dir "$design" --certify --quiet > "$out/design.log" 2>&1 || rc=$?
# 2: the designer refused (no admissible filter for the identified weights): not an error here
[ "$rc" = 0 ] || [ "$rc" = 2 ] \
  || fail "design_qfilter failed on the identified spec (see $out/design.log):" "$out/design.log"
if [ "$rc" = 0 ]; then
  for profile in binomial optimal; do   # reported beside the search (status 1: not certified)
    certify_profile "$design/dob_params.yaml" "$profile" "designed_$profile" \
      || echo "   designed $profile: not certified on the model (reported, not deployed)"
  done
else
  echo "   the designer refused: $(tail -n 1 "$out/design.log" | cut -c1-200)"
fi
# the search starts from the paper's binomial pair with the identified nominal model; its
# noise budget is the paper's W_Q (eq. (23)), its data check the lines of both identifications
python -m dob_tools.identify.deploy "$identified/identified_design.yaml" \
  "$nominal/dob_params.yaml" || fail "could not write the identified nominal model"
echo "   certified search (certify_search): Q shaped for rejection at"
echo "   0.5 rad/s within the noise budget, J_n scaled, from the paper's binomial pair with the"
echo "   identified nominal model"
rc=0
"$here/ros_run.sh" dob_tools certify_search "$params" "$nominal/dob_params.yaml" --profile binomial \
  --data "${data_dirs[@]}" --out "$searched/dob_params.yaml" --json "$searched/search.json" \
  > "$searched/search.log" 2>&1 || rc=$?
[ "$rc" = 0 ] || [ "$rc" = 1 ] \
  || fail "the certified search failed (see $searched/search.log):" "$searched/search.log"
echo "   $(tail -n 1 "$searched/search.log" | cut -c1-200)"
if [ "$rc" = 0 ] && certify_profile "$searched/dob_params.yaml" certified certified; then
  deployed="$searched"; cert_args+=(--certificate "$certs/certified.json")
fi

echo "== 5/7 deploy the certified profile (only what certify passes on the model)"
only=()
if [ "${QUICK:-0}" = 1 ]; then sides=(motor); else sides=(motor link); fi
for side in "${sides[@]}"; do
  for fig in fig10 fig11; do
    only+=(--only "${fig}_${side}_paper_binomial" --only "${fig}_${side}_paper_optimal")
    [ -n "$deployed" ] && only+=(--only "${fig}_${side}_data_certified")
  done
done
# the slow mode at 20 kg, q2 = 0: the paper's optimal pair (it grows there) beside the
# certified profile
only+=(--only slow_mode_paper_optimal)
if [ -n "$deployed" ]; then
  only+=(--only slow_mode_data_certified)
  echo "   $deployed/dob_params.yaml, profile certified"
else
  echo "   no certified data-driven filter: only the paper's filters run (no 'data' runs)"
fi

echo "== 6/7 Figs. 10/11 and the slow mode: $runs_file, $slow_file"
runs_ok=1
"$here/ros_run.sh" dob_tools run_experiments "$runs_file" "$slow_file" "${only[@]}" \
  --out "$fig_bags" --overwrite \
  --set "dd_dir=${deployed:-$design}" "${opts[@]}" || runs_ok=0
analysis_ok=1
"$here/ros_run.sh" dob_tools analyse_experiments "$fig_bags" --out "$report/analysis" \
  "${cert_args[@]}" > "$out/analysis.log" 2>&1 || analysis_ok=0

echo "== 7/7 report"
rep=(--identified "$identified" --out "$report" --analysis "$report/analysis/results.json"
     --search "$searched/search.json")
[ -f "$design/design_record.json" ] && rep+=(--design "$design")
python -m dob_tools.identify.report "${rep[@]}" > "$out/report.log" 2>&1 \
  || fail "the report failed (see $out/report.log):" "$out/report.log"
echo "report:   $report/data_driven_report.md (figures beside it; runs and the model certificates"
echo "          of the deployed profiles: $report/analysis/report.md; certify output: $certs)"
echo "bags:     $id_bags (identification), $fig_bags (Figs. 10/11, slow mode)"
echo "done in $(( $(date +%s) - t_start )) s"
if [ "$runs_ok" = 0 ] || [ "$analysis_ok" = 0 ]; then
  echo "error: $([ "$runs_ok" = 0 ] && echo 'a Fig. 10/11 or slow-mode run failed' || echo 'the analysis refused a run (see '"$out"'/analysis.log)')" >&2
  exit 1
fi
if [ -z "$deployed" ]; then
  echo "no certified data-driven filter: no candidate of the search passes certify on the" \
       "model and the data (exit 3; the tables: $certs, $searched/search.log)" >&2
  exit 3
fi
