# SIGINT / SIGTERM: the step in progress finishes, a checkpoint is written, a
# message says where, exit status 0; resuming from it gives the same final
# checkpoint as an uninterrupted run. Two quick SIGINTs still save cleanly; a
# second train in the same folder is refused while the first runs. A signal
# during a render (train's final test views, render --test / --path / --multipoints) stops it
# within seconds: train as above (status 0, the checkpoint), render with 128 +
# the signal; the views done are whole PNGs, nothing half-written is left.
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

# --- a signal during a render ------------------------------------------------
# The demo's own network (8 x 64) with 16 + 16 samples: a test view takes
# seconds here, so each signal below lands inside a view.
RB=$TMP/render
RA="--config $CFG --datadir $SCENE --basedir $RB --N_rand 32 --N_samples 16 --N_importance 16 --i_print 1
    --i_testset 100000 --kernel_start_iter 2 --N_iters 2"
TD=$RB/$E/testset_000002
# how soon a stopped render must exit (ms): a chunk of rays takes ~0.05 s here;
# the rest is margin for a loaded machine (raise it for sanitizer builds)
LIMIT=${DN_SIGNAL_STOP_MS:-3000}
CK=$RB/$E/ckpt_000002.bin

# wait_for SECONDS TEST...: until TEST holds (0) or the process $PID ends / time is up (1)
wait_for() {
    local n=$(($1 * 20))
    shift
    until "$@"; do
        kill -0 $PID 2>/dev/null || return 1
        n=$((n - 1))
        [ $n -le 0 ] && return 1
        sleep 0.05
    done
}
# stop SIG: sends it to $PID, waits (a watchdog kills it after 20 s); sets RC and DT (ms)
stop() {
    local t0 t1 w
    t0=$(date +%s%N)
    kill -s "$1" $PID
    (sleep 20; kill -9 $PID 2>/dev/null) &
    w=$!
    wait $PID
    RC=$?
    t1=$(date +%s%N)
    kill $w 2>/dev/null
    wait $w 2>/dev/null
    PID=
    DT=$(((t1 - t0) / 1000000))
}
# whole_pngs DIR: every PNG there ends with its IEND chunk, and no temporary file is left
whole_pngs() {
    local f bad=0
    for f in "$1"/*.png; do
        [ -e "$f" ] || continue
        [ "$(tail -c 8 "$f" | od -An -tx1 | tr -d ' \n')" = 49454e44ae426082 ] || { echo "    not a whole PNG: $f"; bad=1; }
    done
    if [ -n "$(find "$1" -name '*.tmp*' 2>/dev/null)" ]; then echo "    left behind: $(find "$1" -name '*.tmp*')"; bad=1; fi
    return $bad
}
npng() { find "$1" -maxdepth 1 -name '[0-9][0-9][0-9].png' 2>/dev/null | wc -l; }

# (1) train: SIGTERM during the final test views (the last checkpoint is on disk)
"$BIN" train $RA >"$TMP/rt.out" 2>"$TMP/rt.err" &
PID=$!
if wait_for 300 test -s "$CK" && wait_for 60 grep -q '^Test views at iteration 2 ' "$TMP/rt.out"; then
    sleep 0.5
    stop TERM
    line=$(grep '^Interrupted' "$TMP/rt.out")
    want="Interrupted at iteration 2; checkpoint $CK; run the same command again to resume."
    if [ $RC -eq 0 ] && [ $DT -le $LIMIT ] && [ "$line" = "$want" ] && [ "$(npng "$TD")" -lt 5 ] && whole_pngs "$TD" &&
        ! grep -q '^Done' "$TMP/rt.out"; then
        ok "train, SIGTERM during the final test views: exit 0 after $DT ms, $(npng "$TD") of 5 views kept, '$line'"
    else
        fail "train, SIGTERM during the final test views: status $RC after $DT ms (want 0, <= $LIMIT), $(npng "$TD") views, '$line': $(head -c 300 "$TMP/rt.err")"
    fi
    # the same command again renders the missing views; SIGINT during that render:
    # status 0 again, the same checkpoint (not rewritten)
    cp "$CK" "$TMP/ck_before"
    "$BIN" train $RA >"$TMP/rt2.out" 2>"$TMP/rt2.err" &
    PID=$!
    if wait_for 120 grep -q '^Test views at iteration 2 (not rendered' "$TMP/rt2.out"; then
        sleep 0.5
        stop INT
        line=$(grep '^Interrupted' "$TMP/rt2.out")
        [ $RC -eq 0 ] && [ $DT -le $LIMIT ] && [ "$line" = "$want" ] && cmp -s "$CK" "$TMP/ck_before" && whole_pngs "$TD" &&
            ok "train rerun, SIGINT while it renders the missing views: exit 0 after $DT ms, checkpoint unchanged" ||
            fail "train rerun, SIGINT during its render: status $RC after $DT ms, '$line': $(head -c 300 "$TMP/rt2.err")"
    else
        fail "train rerun: did not start the missing test views: $(head -c 300 "$TMP/rt2.out") $(head -c 300 "$TMP/rt2.err")"
        kill -9 $PID 2>/dev/null; PID=
    fi
else
    fail "train: never reached the final test views: $(tail -c 300 "$TMP/rt.out") $(head -c 300 "$TMP/rt.err")"
    kill -9 $PID 2>/dev/null; PID=
fi

# (2) render --test: SIGTERM after the first view; status 143, the views done kept
if [ -s "$CK" ]; then
    RD=$RB/$E/renderonly_test_000002
    "$BIN" render $RA --test >"$TMP/rr.out" 2>"$TMP/rr.err" &
    PID=$!
    if wait_for 300 test -e "$RD/000.png"; then
        sleep 0.3
        stop TERM
        n=$(npng "$RD")
        [ $RC -eq 143 ] && [ $DT -le $LIMIT ] && [ "$n" -ge 1 ] && [ "$n" -lt 5 ] && whole_pngs "$RD" &&
            [ "$(wc -l <"$TMP/rr.err")" -eq 1 ] && grep -q "interrupted by SIGTERM after $n of 5 views" "$TMP/rr.err" &&
            [ ! -e "$RD/test_metrics.json" ] && [ ! -e "$RD/test_metrics.txt" ] &&
            ok "render --test, SIGTERM: exit 143 after $DT ms, $n of 5 whole views: $(cat "$TMP/rr.err")" ||
            fail "render --test, SIGTERM: status $RC after $DT ms (want 143, <= $LIMIT), $n views: $(head -c 300 "$TMP/rr.err")"
    else
        fail "render --test: no first view: $(head -c 300 "$TMP/rr.err")"
        kill -9 $PID 2>/dev/null; PID=
    fi

    # (3) render --path (frames, depth maps, video.mp4 with ffmpeg): SIGINT, status 130, no video
    RP=$RB/$E/renderonly_path_000002
    "$BIN" render $RA --path --render_factor 2 >"$TMP/rp.out" 2>"$TMP/rp.err" &
    PID=$!
    if wait_for 300 test -e "$RP/000.png"; then
        sleep 0.3
        stop INT
        [ $RC -eq 130 ] && [ $DT -le $LIMIT ] && whole_pngs "$RP" && [ ! -e "$RP/video.mp4" ] &&
            [ ! -e "$RP/video_depth.mp4" ] && [ "$(npng "$RP")" -lt 120 ] &&
            ok "render --path, SIGINT: exit 130 after $DT ms, $(npng "$RP") whole frames, no video: $(cat "$TMP/rp.err")" ||
            fail "render --path, SIGINT: status $RC after $DT ms (want 130, <= $LIMIT): $(head -c 300 "$TMP/rp.err")"
    else
        fail "render --path: no first frame: $(head -c 300 "$TMP/rp.err")"
        kill -9 $PID 2>/dev/null; PID=
    fi

    # (4) render --multipoints (5 renders of the view, then the files): SIGINT, status 130, nothing written
    RM=$RB/$E/multipoints_000002
    "$BIN" render $RA --multipoints 1 >"$TMP/rm.out" 2>"$TMP/rm.err" &
    PID=$!
    if wait_for 300 grep -q '^Rendering the 5 kernel points' "$TMP/rm.out"; then
        sleep 0.3
        stop INT
        [ $RC -eq 130 ] && [ $DT -le $LIMIT ] && [ ! -e "$RM" ] && [ "$(wc -l <"$TMP/rm.err")" -eq 1 ] &&
            grep -q "interrupted by SIGINT: nothing written" "$TMP/rm.err" &&
            ok "render --multipoints, SIGINT: exit 130 after $DT ms, nothing written: $(cat "$TMP/rm.err")" ||
            fail "render --multipoints, SIGINT: status $RC after $DT ms (want 130, <= $LIMIT), $(ls "$RM" 2>&1 | head -3): $(head -c 300 "$TMP/rm.err")"
    else
        fail "render --multipoints: never started: $(head -c 300 "$TMP/rm.err")"
        kill -9 $PID 2>/dev/null; PID=
    fi
fi

cli_finish
