#!/usr/bin/env bash
# Runs fuzz targets one after another, coverage-guided (libFuzzer via cargo-fuzz, nightly), each
# for RUNS executions on one core, and prints one table row per target for docs/reliability.md:
# | target | executions | time | coverage (libFuzzer `cov`) | corpus (entries/bytes) | crash files |
#
#   fuzz/run.sh [target…]          (default: every target; RUNS=1000000, MAX_S=0)
#
# New inputs go to $FUZZ_WORK/corpus/<target> (default /tmp/activetouch-fuzz); the checked-in
# corpus and regressions are read only. A crash leaves its input in $FUZZ_WORK/artifacts/.
set -euo pipefail
cd "$(dirname "$0")"
RUNS="${RUNS:-1000000}"
MAX_S="${MAX_S:-0}"   # a time cap per target in seconds (0: none); a capped run reports its count
WORK="${FUZZ_WORK:-/tmp/activetouch-fuzz}"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v '^activetouch')
fi
cargo +nightly fuzz build -s none -a >&2
here="$(pwd)"
bin="$here/target/x86_64-unknown-linux-gnu/release"
for t in "${targets[@]}"; do
  mkdir -p "$WORK/corpus/$t" "$WORK/artifacts/$t" "$WORK/logs/$t"
  dirs=("$WORK/corpus/$t" "$here/corpus/$t")
  if [ -d "$here/regressions/$t" ]; then dirs+=("$here/regressions/$t"); fi
  # the real TacTip frame of the shared fixtures, read in place (never copied into the project)
  shared="${ACTIVETOUCH_SHARED:-$here/../../shared}"
  if [ "$t" = tactip_png ] && [ -d "$shared/fixtures/real" ]; then dirs+=("$shared/fixtures/real"); fi
  rm -f "$WORK/logs/$t/fuzz-0.log"
  status=0
  (cd "$WORK/logs/$t" && "$bin/$t" "${dirs[@]}" -runs="$RUNS" -max_total_time="$MAX_S" -jobs=1 -workers=1 \
      -rss_limit_mb=2048 -max_len=65536 -artifact_prefix="$WORK/artifacts/$t/" \
      >/dev/null 2>&1) || status=$?
  log="$WORK/logs/$t/fuzz-0.log"
  done_line=$(grep -o 'Done [0-9]* runs in [0-9]* second(s)' "$log" 2>/dev/null | tail -1 || true)
  # libFuzzer's last status line: `#1000000 DONE cov: … ft: … corp: 120/9811b … exec/s: …`
  stats=$(grep -E '^#[0-9]+' "$log" 2>/dev/null | tail -1 || true)
  runs=$(sed -n 's/^Done \([0-9]*\) runs in \([0-9]*\) second(s)$/\1/p' <<<"$done_line")
  secs=$(sed -n 's/^Done \([0-9]*\) runs in \([0-9]*\) second(s)$/\2/p' <<<"$done_line")
  cov=$(grep -o 'cov: [0-9]*' <<<"$stats" | cut -d' ' -f2 || true)
  corp=$(grep -o 'corp: [0-9]*/[0-9]*[a-zA-Z]*' <<<"$stats" | cut -d' ' -f2 || true)
  crashes=$(find "$WORK/artifacts/$t" -type f | wc -l)
  if [ -n "$runs" ]; then
    echo "| \`$t\` | $runs | $secs s | ${cov:-?} | ${corp:-?} | $crashes |"
  else
    echo "| \`$t\` | no Done line (exit $status; last: ${stats:-none}) | | | | $crashes |"
  fi
done
