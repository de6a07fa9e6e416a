#!/usr/bin/env bash
# Wake-up latency of rackfeederd (sim backend, SCHED_FIFO) beside
# cyclictest -m -p80 -i3000 in the same run, both for DURATION seconds
# (default 60), and both distributions printed.
#
#   [SPIN_US=100] benches/daemon_latency.sh [DURATION_S]
#
# Installs rt-tests (cyclictest) with apt-get if missing. Needs root (or
# CAP_SYS_NICE) for SCHED_FIFO; without it the daemon warns and carries on.
set -euo pipefail
DUR="${1:-60}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/tmp/target-daemon}"
OUT="$(mktemp -d /tmp/rackfeederd-bench.XXXXXX)"

if ! command -v cyclictest >/dev/null 2>&1; then
    echo "installing rt-tests (cyclictest) ..." >&2
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq >/dev/null
    $SUDO apt-get install -y -qq rt-tests >/dev/null
fi

cargo build --release -q -p rackfeederd --manifest-path "$ROOT/Cargo.toml"
BIN="$CARGO_TARGET_DIR/release/rackfeederd"

cat > "$OUT/daemon.toml" <<TOML
[trajectory]
source = "waypoints"
waypoints = [[0.0, 0.45], [1.5, 1.53], [0.0, 0.45]]
dwell = 1.0
[rt]
period_us = 3000
spin_us = ${SPIN_US:-100}
priority = 80
mlock = true
[safety]
max_deadline_misses = 1000000
[telemetry]
path = "$OUT/telemetry.csv"
[run]
exit_when_done = false
TOML

# Time stolen from this VM by the hypervisor (the 8th value of the "cpu" line
# of /proc/stat, in USER_HZ ticks) over the run: stalls that no setting of a
# guest process can absorb.
steal() { awk '/^cpu / { print $9 }' /proc/stat; }
HZ="$(getconf CLK_TCK)"
STEAL0="$(steal)"
echo "running both for ${DUR} s (output in $OUT) ..." >&2
cyclictest -m -p80 -i3000 -q -D "${DUR}s" -h 20000 >"$OUT/cyclictest.txt" 2>&1 &
CT=$!
"$BIN" --config "$OUT/daemon.toml" --duration "$DUR" 2>"$OUT/daemon.txt" || true
wait "$CT" || true
STEAL1="$(steal)"

echo "=== rackfeederd (wake-up lateness vs. absolute deadline) ==="
cat "$OUT/daemon.txt"
echo
echo "=== cyclictest -m -p80 -i3000 (latency, us) ==="
# The histogram: one line per us "NNNNN count"; compute p50/p99/p99.9/max.
awk '
  /^[0-9]+[ \t]+[0-9]+/ { us=$1+0; n=$2+0; if (n>0) { h[us]+=n; tot+=n; if (us>mx) mx=us; if (us>=3000) late+=n } }
  /# Max Latencies:/ { maxline=$0 }
  /# Histogram Overflows:/ { ovf=$0 }
  END {
    if (tot==0) { print "no histogram (see raw output)"; exit }
    split("0.5 0.99 0.999", q, " "); acc=0; qi=1
    for (us=0; us<=mx && qi<=3; us++) { acc+=h[us]; while (qi<=3 && acc>=q[qi]*tot) { printf "p%s %d us\n", q[qi]*100, us; qi++ } }
    printf "max %d us (samples %d)\n", mx, tot; if (maxline!="") print maxline; if (ovf!="") print ovf
    printf "wake-ups >= one period (3000 us) late: %d (+ histogram overflows)\n", late
  }' "$OUT/cyclictest.txt"
grep -E "^# (Min|Avg|Max) Latencies" "$OUT/cyclictest.txt" || true
echo
echo "=== the VM ==="
echo "steal time during the run: $(( (STEAL1 - STEAL0) * 1000 / HZ )) ms over both vCPUs"
