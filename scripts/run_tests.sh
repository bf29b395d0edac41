#!/usr/bin/env bash
# The test command: set everything up (scripts/setup_env.sh), then run every package's tests
# (colcon test) and the cross-package tests in test/, then report with colcon test-result.
# Exits non-zero on any failure or error, and when no test was collected at all.
#   ./scripts/run_tests.sh          every test; test/ on DOB_TEST_JOBS pytest-xdist workers (2)
#   ./scripts/run_tests.sh --fast   the tests that start no process and take seconds at most
#                                   (pytest -m "not ros and not slow")
set -euo pipefail
fast=0
case "${1:-}" in
  --fast) fast=1 ;;
  "") ;;
  *) echo "usage: $0 [--fast]" >&2; exit 2 ;;
esac
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
cd "$root"
"$here/setup_env.sh"
# shellcheck source=env.sh
. "$here/env.sh"
# isolation is the tests' business: LOCALHOST and a domain of this run (the harness moves to a
# fresh domain per test from DOB_TEST_DOMAIN_ID, else from its own pid)
dob_ros_isolation
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"

rm -rf build/_workspace_tests
# stale results of an earlier run must not count; on a fresh clone there is no build/ to search
if [ -d build ]; then find build -name 'pytest.xml' -delete; fi

status=0
if [ "$fast" = 1 ]; then
  # colcon passes --pytest-args on to pytest; an argument that looks like an option of its own
  # is written with a leading space (colcon strips it)
  select=(-m "not ros and not slow")
  colcon_select=(--pytest-args " -m" "not ros and not slow" " -n" "2" " --dist" "loadfile")
  executor=(--executor parallel --parallel-workers 2)
  workers=()
  echo "[test] fast tier: no process, nothing slow (-m \"not ros and not slow\")"
else
  select=()
  colcon_select=()
  executor=(--executor sequential)
  # the harness gives every xdist worker its own ROS domains; a test file stays on one worker
  workers=(-n "${DOB_TEST_JOBS:-2}" --dist loadfile)
fi
echo "[test] colcon test (package tests) ..."
colcon test --base-paths src "${executor[@]}" "${colcon_select[@]}" \
  --event-handlers console_cohesion+ summary+ --return-code-on-test-failure || status=1

# test/test_docs.py runs every doctest of the packages' modules (and checks the docs' file
# references), so the doctests are part of this command
echo "[test] pytest test/ (cross-package tests, the doctests of src/) ..."
mkdir -p build/_workspace_tests
python -m pytest test -q -p no:cacheprovider "${select[@]}" "${workers[@]}" \
  --junitxml=build/_workspace_tests/pytest.xml -o junit_suite_name=workspace_tests || status=1

echo "[test] colcon test-result --verbose"
summary=$(colcon test-result --test-result-base build --verbose) || status=1
echo "$summary"
total=$(echo "$summary" | sed -n 's/^Summary: \([0-9]*\) tests.*/\1/p' | tail -n 1)
if [ -z "$total" ] || [ "$total" -eq 0 ]; then
  echo "[test] FAILED: no test was collected" >&2
  exit 1
fi
if [ "$status" -ne 0 ]; then
  echo "[test] FAILED (see above)" >&2
  exit 1
fi
echo "[test] all $total tests passed"
