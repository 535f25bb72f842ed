# SIGINT / SIGTERM: the step in progress finishes, a checkpoint is written, a
# message says where, exit status 0; resuming from it gives the same final
# checkpoint as an uninterrupted run. Two quick SIGINTs still save cleanly; a
# second train in the same folder is refused while the first runs.
# usage: bash cli_signals.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_signals.XXXXXX")
PID=
trap '[ -n "$PID" ] && kill -9 $PID 2>/dev/null; rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

tiny_mlp 100000

# start a long run, wait for iteration $2, send the signals ($3...), wait for it
signal_run() {
    local base=$1 target=$2 log=$3
    shift 3
    "$BIN" train $(args "$base") --N_iters 100000 >"$TMP/$log.out" 2>"$TMP/$log.err" &
    PID=$!
    local n=0
    until grep -q "^\[TRAIN\] Iter: $target " "$TMP/$log.out" 2>/dev/null; do
        kill -0 $PID 2>/dev/null || break
        sleep 0.02
        n=$((n + 1))
        [ $n -gt 15000 ] && break # 5 minutes on a very busy machine
    done
    if [ -n "${BEFORE_SIGNAL:-}" ]; then "$BEFORE_SIGNAL"; fi
    for s in "$@"; do
        if [ "$s" = pause ]; then sleep 0.1; else kill -s "$s" $PID 2>/dev/null; fi
    done
    wait $PID
    local rc=$?
    PID=
    return $rc
}

# interrupted at N: the message, the checkpoint; resumed to N + 3 == uninterrupted N + 3
check_interrupt() {
    local name=$1 base=$2 log=$3 rc=$4
    [ $rc -eq 0 ] || { fail "$name: exit status $rc, expected 0: $(head -c 300 "$TMP/$log.err")"; return; }
    local line n
    line=$(grep '^Interrupted at iteration' "$TMP/$log.out")
    n=$(echo "$line" | awk '{print $4}' | tr -d ';')
    local ck=$base/$E/$(printf 'ckpt_%06d.bin' "$n")
    [ "$line" = "Interrupted at iteration $n; checkpoint $ck; run the same command again to resume." ] ||
        { fail "$name: message '$line'"; return; }
    [ "$(grep -c '^Interrupted' "$TMP/$log.out")" -eq 1 ] || fail "$name: the message was printed more than once"
    [ -s "$ck" ] || { fail "$name: $ck missing"; return; }
    ls "$base/$E" | grep -q '\.tmp$' && fail "$name: .tmp file left behind"
    local last
    last=$(grep -o '^\[TRAIN\] Iter: [0-9]*' "$TMP/$log.out" | tail -1 | awk '{print $3}')
    [ "$last" = "$n" ] || fail "$name: last step printed $last, checkpoint at $n"
    "$BIN" train $(args "$base") --N_iters $((n + 3)) >"$TMP/$log.r.out" 2>"$TMP/$log.r.err" ||
        { fail "$name: resume: exit status $?: $(head -c 300 "$TMP/$log.r.err")"; return; }
    grep -q "Resuming from $ck (iteration $n)" "$TMP/$log.r.out" || fail "$name: resume did not start from $ck"
    "$BIN" train $(args "$TMP/ref_$log") --N_iters $((n + 3)) >/dev/null 2>"$TMP/$log.ref.err" ||
        { fail "$name: reference run: $(head -c 300 "$TMP/$log.ref.err")"; return; }
    local f=$(printf 'ckpt_%06d.bin' $((n + 3)))
    if cmp -s "$TMP/ref_$log/$E/$f" "$base/$E/$f"; then
        ok "$name at iteration $n: exit 0, '$line'; resumed to $((n + 3)) = uninterrupted, byte for byte"
    else
        fail "$name at iteration $n: resumed run's $f differs from the uninterrupted run's"
    fi
}

signal_run "$TMP/int" 5 int INT
check_interrupt SIGINT "$TMP/int" int $?

# a second train in the same folder while this one runs: refused, the first unharmed
second_train() {
    "$BIN" train $(args "$TMP/term") --N_iters 100000 >"$TMP/second.out" 2>"$TMP/second.err"
    echo $? >"$TMP/second.rc"
}
BEFORE_SIGNAL=second_train signal_run "$TMP/term" 4 term TERM
rc=$?
check_interrupt SIGTERM "$TMP/term" term $rc
src=$(cat "$TMP/second.rc")
[ "$src" = 2 ] && grep -q 'another deblur-nerf train is running' "$TMP/second.err" &&
    [ "$(wc -l <"$TMP/second.err")" -eq 1 ] && ok "a second train in the same folder: exit 2, $(cat "$TMP/second.err")" ||
    fail "a second train in the same folder: status $src: $(cat "$TMP/second.err")"

# two SIGINTs in quick succession (the second during the step or the save): one clean save
signal_run "$TMP/int2" 6 int2 INT pause INT
check_interrupt "two SIGINTs" "$TMP/int2" int2 $?

# three SIGINTs at once: exits at once (130) or after the save (0); what is on disk loads
signal_run "$TMP/int3" 3 int3 INT INT INT
rc=$?
if [ $rc -eq 130 ] || [ $rc -eq 0 ]; then
    "$BIN" train $(args "$TMP/int3") --N_iters 12 >"$TMP/int3.r.out" 2>"$TMP/int3.r.err"
    r=$?
    [ $r -eq 0 ] && ! grep -q corrupt "$TMP/int3.r.err" && ok "three SIGINTs: exit $rc, the checkpoints on disk load" ||
        fail "three SIGINTs: resume after them: status $r: $(cat "$TMP/int3.r.err")"
else
    fail "three SIGINTs: exit status $rc, expected 130 or 0"
fi

cli_finish
