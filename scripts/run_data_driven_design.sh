#!/usr/bin/env bash
# The data-driven design loop as one command: identification runs (recorded as MCAP
# bags through the experiment runner: src/dob_tools/config/experiments/identification.yaml)
# -> FRFs -> design spec (identify_joints) -> design_qfilter -> certificates (on the fitted
# weights and on the measured data) -> deploy the data-driven profile (the designer's
# dob_params.yaml) -> Figs. 10/11 with it beside the paper's filters
# (config/experiments/data_driven.yaml) -> report (Markdown + PNG).
#
# Usage: scripts/run_data_driven_design.sh [OUT_DIR]          (default results_data_driven/)
# Environment: QUICK=1 (2 conditions - 0 kg q2 = pi and 20 kg q2 = pi/2 - instead of 9, and the
#              Fig. 10/11 runs at the motor side only), JOBS (runs side by side, default: the
#              number of cores),
#              ATTEMPTS (of a run whose bag misses samples, default 3),
#              SCALES (PD gain scales tried when no filter certifies at the gains of the runs,
#              comma separated; default 0.5,...,0.025; empty: no search),
#              DOB_DOMAIN_BASE (ROS domain of the first run, default $ROS_DOMAIN_ID, else 100),
#              REUSE_BAGS=1 (keep the identification bags of an earlier call in OUT_DIR and
#              start from step 3).
# Exit status: 0 when a certified data-driven filter was designed, deployed and run; 1 when a
# step failed (its reason is printed); 3 when the loop ran through but no filter certifies for
# the measured family (the report says why, with the numbers) - the runs labelled "data" then
# use the identified nominal model with the paper's filters (not certified).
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
params="$ctrl_share/config/paper_dob.yaml"
id_bags="$out/identification_bags"; identified="$out/identified"; design="$out/design"
scaled="$out/design_scaled"; fig_bags="$out/bags"; report="$out/report"
nominal="$out/nominal_only"
if [ "${REUSE_BAGS:-0}" = 1 ]; then
  rm -rf "$identified" "$design" "$scaled" "$nominal" "$fig_bags" "$report"
else
  rm -rf "$id_bags" "$identified" "$design" "$scaled" "$nominal" "$fig_bags" "$report"
fi
mkdir -p "$id_bags" "$identified" "$report"

# conditions (index in identification.yaml) and their payloads
if [ "${QUICK:-0}" = 1 ]; then conds=(2 7); else conds=(0 1 2 3 4 5 6 7 8); fi
all_payloads=(0 0 0 10 10 10 20 20 20)
only=(); bags=(); payloads=()
for c in "${conds[@]}"; do
  for j in joint1 joint2; do only+=(--only "id_c${c}_$j"); bags+=("$id_bags/id_c${c}_$j"); done
  payloads+=("${all_payloads[$c]}")
done
payload_list=$(IFS=,; echo "${payloads[*]}")

echo "== 2/7 identification runs: ${#bags[@]} runs of $id_file (${#conds[@]} conditions)"
if [ "${REUSE_BAGS:-0}" = 1 ]; then
  for b in "${bags[@]}"; do [ -d "$b" ] || fail "REUSE_BAGS=1: no bag $b"; done
  echo "   reusing $id_bags"
else
  "$here/ros_run.sh" dob_tools run_experiments "$id_file" "${only[@]}" --out "$id_bags" --overwrite \
    "${opts[@]}" || fail "an identification run failed (reasons above, logs in $id_bags/logs)"
fi

echo "== 3/7 identification: FRFs, fits, W_U, E, W_Q -> design spec"
"$here/ros_run.sh" dob_tools identify_joints "${bags[@]}" --controller-params "$params" \
  --profile binomial --payloads "$payload_list" --certify-scales "$scales" \
  --out "$identified" > "$out/identify.log" 2>&1 \
  || fail "identify_joints failed (see $out/identify.log):" "$out/identify.log"
sed -e 's/^/   /' "$out/identify.log"

# design_strict SPEC DIR LOG NAME WHERE: design_qfilter --strict on SPEC into DIR (output in
# LOG). Status 0: certified; 2: the designer refused (DIR removed, "refused WHERE: <its last
# line>" printed); any other status of the designer ends the script with its log (fail).
design_strict() {
  local rc=0
  "$here/ros_run.sh" dob_tools design_qfilter "$1" --out-dir "$2" --strict --quiet \
    > "$3" 2>&1 || rc=$?
  [ "$rc" = 0 ] && return 0
  [ "$rc" = 2 ] || fail "design_qfilter failed on the $4 spec (see $3):" "$3"
  rm -rf "$2" || fail "cannot remove $2"
  echo "   refused $5: $(tail -n 1 "$3" | cut -c1-240)"
  return 2
}

echo "== 4/7 Q-filter design on the identified spec (certificate on the fitted weights)"
deployed=""
if design_strict "$identified/identified_design.yaml" "$design" "$out/design.log" \
    identified "at the gains of the runs"; then
  deployed="$design"
  echo "   certified at the gains of the runs: $design/certificate.txt"
elif [ -f "$identified/identified_design_scaled.yaml" ]; then
  if design_strict "$identified/identified_design_scaled.yaml" "$scaled" \
      "$out/design_scaled.log" scaled "at the scaled gains too"; then
    deployed="$scaled"
    echo "   certified at scaled PD gains (labelled 'scaled gains'): $scaled/certificate.txt"
  fi
else
  echo "   no PD gain scale of [$scales] certifies (identification.json: study.certify_search)"
fi

echo "== 5/7 deploy the data-driven profile"
only=()
if [ "${QUICK:-0}" = 1 ]; then sides=(motor); else sides=(motor link); fi
for side in "${sides[@]}"; do
  for f in binomial optimal; do
    for fig in fig10 fig11; do
      only+=(--only "${fig}_${side}_paper_$f" --only "${fig}_${side}_data_$f")
    done
  done
done
if [ -n "$deployed" ]; then
  echo "   $deployed/dob_params.yaml (profiles binomial, optimal; gains and nominal model of the spec)"
else
  mkdir -p "$nominal"
  python -m dob_tools.identify.deploy "$identified/identified_design.yaml" \
    "$nominal/dob_params.yaml" || fail "could not write the identified nominal model"
  echo "   no certified data-driven filter: the 'data' runs use the identified nominal model"
  echo "   with the paper's filters, NOT certified: $nominal/dob_params.yaml"
fi

echo "== 6/7 Figs. 10/11: $runs_file"
runs_ok=1
"$here/ros_run.sh" dob_tools run_experiments "$runs_file" "${only[@]}" --out "$fig_bags" --overwrite \
  --set "dd_dir=${deployed:-$nominal}" "${opts[@]}" || runs_ok=0
analysis_ok=1
"$here/ros_run.sh" dob_tools analyse_experiments "$fig_bags" --out "$report/analysis" \
  > "$out/analysis.log" 2>&1 || analysis_ok=0

echo "== 7/7 report"
rep=(--identified "$identified" --out "$report" --analysis "$report/analysis/results.json")
[ -z "$deployed" ] && rep+=(--nominal-only "$nominal/dob_params.yaml")
[ "$deployed" = "$design" ] && [ -n "$deployed" ] && rep+=(--design "$design")
[ "$deployed" = "$scaled" ] && [ -n "$deployed" ] && rep+=(--scaled-design "$scaled")
python -m dob_tools.identify.report "${rep[@]}" > "$out/report.log" 2>&1 \
  || fail "the report failed (see $out/report.log):" "$out/report.log"
echo "report:   $report/data_driven_report.md (figures beside it; runs: $report/analysis/report.md)"
echo "bags:     $id_bags (identification), $fig_bags (Figs. 10/11)"
echo "done in $(( $(date +%s) - t_start )) s"
if [ "$runs_ok" = 0 ] || [ "$analysis_ok" = 0 ]; then
  echo "error: $([ "$runs_ok" = 0 ] && echo 'a Fig. 10/11 run failed' || echo 'the analysis refused a run (see '"$out"'/analysis.log)')" >&2
  exit 1
fi
if [ -z "$deployed" ]; then
  echo "no certified data-driven filter exists for the measured family at the tried gains;" \
       "the 'data' runs used the identified nominal model, not certified (exit 3; why: the report)" >&2
  exit 3
fi
