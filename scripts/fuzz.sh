#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz (clang, ASan + UBSan) in build-fuzz/ and runs
# each for a set time, starting from tests/fuzz/corpus/<name>/ plus the regression inputs.
# New interesting inputs go to build-fuzz/corpus/<name>/ (the committed seeds stay small);
# a crash, leak, timeout or OOM writes its input to build-fuzz/findings/<name>/ and is
# listed at the end.
#   scripts/fuzz.sh                  every target, 60 s each
#   scripts/fuzz.sh 300              every target, 300 s each
#   scripts/fuzz.sh 120 ply csv      only these targets
#   JOBS=2 scripts/fuzz.sh           build with 2 jobs (default 1)
# A finding: fix the reader, copy the input to tests/fuzz/regressions/<name>/ (the normal
# ctest then replays it: fuzz:replay_<name>).
set -uo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
jobs="${JOBS:-1}"
all=(ply csv meta_yaml scene_yaml bag_config messages pointcloud2 ros1_bag mcap_bag)
targets=("$@")
[[ ${#targets[@]} -eq 0 ]] && targets=("${all[@]}")

bash scripts/install-deps.sh --fuzz || exit 1
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
      -DTRAIL_BUILD_TESTS=ON -DTRAIL_FUZZ=ON >/dev/null || exit 1
build=()
for t in "${targets[@]}"; do build+=(--target "fuzz_$t"); done
cmake --build build-fuzz -j"$jobs" "${build[@]}" || exit 1

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:symbolize=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
status=0
summary=()
for t in "${targets[@]}"; do
  bin="build-fuzz/tests/fuzz/fuzz_$t"
  if [[ ! -x "$bin" ]]; then
    summary+=("$t: not built (bag targets need trail_sensors_bag)")
    continue
  fi
  work="build-fuzz/corpus/$t"
  findings="build-fuzz/findings/$t"
  mkdir -p "$work" "$findings"
  log="build-fuzz/fuzz_$t.log"
  seeds=(tests/fuzz/corpus/"$t")
  [[ -d tests/fuzz/regressions/$t ]] && seeds+=(tests/fuzz/regressions/"$t")
  echo "fuzz: $t for ${seconds} s (log $log)"
  # -timeout: one input running longer than 10 s is a hang; -rss_limit_mb: an allocation
  # sized from the input that is not guarded shows up as an OOM finding.
  "$bin" "$work" "${seeds[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
         -max_len=65536 -print_final_stats=1 -artifact_prefix="$findings/" >"$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
  found=$(ls "$findings" 2>/dev/null | wc -l)
  if [[ $rc -ne 0 || $found -gt 0 ]]; then
    status=1
    summary+=("$t: FINDINGS (exit $rc, ${execs:-?} runs, $cov): $(ls "$findings" | tr '\n' ' ')")
    grep -m1 -E 'ERROR: |runtime error|contract violated' "$log" | sed 's/^/    /'
  else
    summary+=("$t: ok (${execs:-?} runs, $cov)")
  fi
done
echo "fuzz summary (${seconds} s per target):"
printf '  %s\n' "${summary[@]}"
exit $status
