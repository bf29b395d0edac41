#!/usr/bin/env bash
# The main job: set up, design the Q-filters, deploy the designer's output, run the paper's
# experiments (src/dob_tools/config/experiments/paper.yaml: Figs. 9-11 with the designed paper
# pair, the certified pair beside them, a swap binomial -> optimal on the running controller),
# record each as an MCAP bag, analyse. Every deployed profile gets its model certificate
# (`certify --model`, OUT_DIR/certificates/<file>_<profile>.json, a section of the report); a
# profile that is not certified (the paper's optimal pair) is still run - this reproduces the
# paper - and its verdict is stated.
#
# Usage: scripts/run_paper_experiments.sh [OUT_DIR [EXTRA_EXPERIMENT_FILE ...]]   (default results/)
# Environment: RATE (control/simulation rate [Hz] of every run, default: the file's, 1000),
#              REALTIME=1 (wall-clock timing instead of lockstep),
#              JOBS (runs side by side, each in its own ROS domain; default: the number of
#              cores; lockstep runs are composed, one process each),
#              ATTEMPTS (of a run whose bag misses the loop's start or samples; default 3),
#              DOB_DOMAIN_BASE (ROS domain of the first run, default $ROS_DOMAIN_ID, else 100).
# A failing step (design, a run, the analysis) fails the job with its reason.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="$(mkdir -p "${1:-$root/results}" && cd "${1:-$root/results}" && pwd)"
shift $(( $# > 0 ? 1 : 0 ))
extra=("$@")
opts=()
[ -n "${RATE:-}" ] && opts+=(--rate "$RATE")
[ "${REALTIME:-0}" = 1 ] && opts+=(--timing realtime)
[ -n "${JOBS:-}" ] && opts+=(--jobs "$JOBS")
[ -n "${ATTEMPTS:-}" ] && opts+=(--attempts "$ATTEMPTS")
opts+=(--domain-base "${DOB_DOMAIN_BASE:-${ROS_DOMAIN_ID:-100}}")
t_start=$(date +%s)

echo "== 1/6 set-up"
"$here/setup_env.sh"
# shellcheck source=lib/ros_env.sh
. "$here/lib/ros_env.sh"
dob_activate
share=$(dob_share dob_tools)
spec="$share/config/design/paper_design.yaml"
experiments="$share/config/experiments/paper.yaml"
design="$out/design"
bags="$out/bags"
certs="$out/certificates"
rm -rf "$bags" "$design" "$certs"
mkdir -p "$bags" "$design" "$certs"

echo "== 2/6 Q-filter design: $spec"
if ! "$here/ros_run.sh" dob_tools design_qfilter "$spec" --out-dir "$design" --quiet \
    > "$out/design.log" 2>&1; then
  echo "error: the Q-filter design failed (see $out/design.log):" >&2
  tail -n 3 "$out/design.log" >&2
  exit 1
fi
sed -n -E '/^joint|^  gamma|^  \[/p' "$design/certificate.txt" | cut -c1-110
echo "   certificate: $design/certificate.txt"

echo "== 3/6 deploy the designer's output"
echo "   certified pair (as written by design_qfilter): $design/dob_params.yaml"
echo "   paper pair (the record's filters for the paper's weights): $design/deployed_paper_pair.yaml"
python -m dob_tools.experiments.deploy "$design/design_record.json" \
  "$design/deployed_paper_pair.yaml"

echo "== 4/6 model certificate of each deployed profile (certify --model, default workspace)"
cert_args=()
for pair in "paper_pair:$design/deployed_paper_pair.yaml" "certified:$design/dob_params.yaml"; do
  for profile in binomial optimal; do
    name="${pair%%:*}_$profile"
    rc=0
    "$here/ros_run.sh" dob_tools certify "${pair#*:}" --profile "$profile" --model \
      --json "$certs/$name.json" > "$certs/$name.txt" 2>&1 || rc=$?
    if [ "$rc" != 0 ] && [ "$rc" != 1 ]; then   # 1 = not certified: reported, not an error
      echo "error: certify failed on ${pair#*:} profile $profile (see $certs/$name.txt):" >&2
      tail -n 3 "$certs/$name.txt" >&2
      exit 1
    fi
    echo "   $name: $(tail -n 1 "$certs/$name.txt" | cut -c1-140)"
    cert_args+=(--certificate "$certs/$name.json")
  done
done

echo "== 5/6 experiments: $experiments ${extra[*]}"
# a failed run fails the job - after the analysis, which reports it beside the others
runs_ok=1
"$here/ros_run.sh" dob_tools run_experiments "$experiments" "${extra[@]}" --out "$bags" --overwrite \
  --set "design_dir=$design" "${opts[@]}" || runs_ok=0

echo "== 6/6 analysis"
analysis_ok=1
"$here/ros_run.sh" dob_tools analyse_experiments "$bags" --out "$out/report" "${cert_args[@]}" \
  || analysis_ok=0
echo
echo "deployed: $design/deployed_paper_pair.yaml (paper pair), $design/dob_params.yaml (certified pair);"
echo "          what each run actually loaded: 'Deployed filters' in the report, live_parameters in $bags/<run>.json"
echo "report:   $out/report/report.md (figures beside it), numbers: $out/report/results.json"
echo "model certificates of the deployed profiles: $certs/*.json (tables: $certs/*.txt)"
echo "bags:     $bags (ros2 bag info / Foxglove / rosbags open them)"
echo "done in $(( $(date +%s) - t_start )) s"
if [ "$runs_ok" = 0 ] || [ "$analysis_ok" = 0 ]; then
  echo "error: $([ "$runs_ok" = 0 ] && echo 'a run failed' || echo 'the analysis refused a run')" \
       "(reasons above and in $out/report/report.md)" >&2
  exit 1
fi
