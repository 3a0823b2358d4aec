#!/usr/bin/env bash
# One sitting of the offline loop's speed targets (issue 11), BENCHMARKS.md's "one sitting"
# tables: the plain Python loop as the baseline at the start and at the end, and between them
# each `tuner` binary given, alternately, on the same commands (with two binaries, old and new
# meet the same moods of the host).
#
#   scripts/offline-sitting.sh OUTDIR TUNER [TUNER...]
#   e.g. scripts/offline-sitting.sh runs/sitting target/release/tuner
#
# REPEAT (default 3) is how many times each command runs per binary; robust GWO (10-20 s)
# runs once. Needs numpy for the baseline (`pip install numpy`). Prints one line a run
# (label, binary, wall and user seconds by GNU time), then a summary: per command and binary
# the median and the minimum wall time over the repeats, and the median over the Python
# loop's median of the sitting. Nothing else should run meanwhile: this host's speed varies
# by up to 2x from one minute to the next, which the Python loop's time shows.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 OUTDIR TUNER [TUNER...]" >&2; exit 2; }
out=$1; shift
repeat=${REPEAT:-3}
mkdir -p "$out"
log="$out/runs.txt"
: > "$log"

python_loop() {
  local line
  line=$(python3 tuner/benches/closed_loop_numpy.py 3)
  echo "python: $line"
  echo "python - $(sed -n 's/.*median \([0-9]*\) ms.*/\1/p' <<<"$line") ms" >> "$log"
}

timed() { # label binary args...
  local label=$1 bin=$2; shift 2
  /usr/bin/time -f "%e %U" -o "$out/time" "$bin" "$@" >/dev/null 2>"$out/stderr" ||
    { echo "$label $bin failed:" >&2; cat "$out/stderr" >&2; exit 1; }
  printf '%-10s %-40s wall %6s s  user %6s s\n' "$label" "$bin" $(cat "$out/time")
  echo "$label $bin $(cat "$out/time")" >> "$log"
}

python_loop
for _ in $(seq "$repeat"); do
  for bin in "$@"; do
    timed sweep256 "$bin" sweep --runs 256 --uncertainty 0 --threads 1 --no-plots \
      --out "$out/sweep256"
    timed sweep1000 "$bin" sweep --runs 1000 --uncertainty 20 --threads 0 --no-plots \
      --out "$out/sweep1000"
  done
done
# tuner gwo refuses to replace an earlier run's files, and older binaries have no --force.
for criterion in ise itse iae itae; do
  for _ in $(seq "$repeat"); do
    for bin in "$@"; do
      rm -f "$out/gwo-$criterion"/gains*
      timed "gwo-$criterion" "$bin" gwo --criterion "$criterion" \
        --out "$out/gwo-$criterion/gains.toml"
    done
  done
done
for bin in "$@"; do
  rm -f "$out/robust"/gains*
  timed robust32 "$bin" gwo --criterion iae --robust 32 --uncertainty 20 --delay-ms 3 \
    --out "$out/robust/gains.toml"
done
python_loop

python3 - "$log" <<'EOF'
import statistics, sys
runs, python = {}, []
for line in open(sys.argv[1]):
    label, binary, *values = line.split()
    if label == "python":
        python.append(float(values[0]) / 1000)
        continue
    runs.setdefault((label, binary), []).append(float(values[0]))
base = statistics.median(python)
print(f"\nsummary: the Python loop {', '.join(f'{p:.2f}' for p in python)} s (median {base:.2f} s)")
print(f"{'command':10s} {'binary':40s} {'median':>8s} {'min':>8s} {'/ python':>9s}")
for (label, binary), walls in runs.items():
    m = statistics.median(walls)
    print(f"{label:10s} {binary:40s} {m:7.2f}s {min(walls):7.2f}s {m / base:9.4f}")
EOF
