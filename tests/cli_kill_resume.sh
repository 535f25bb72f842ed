# Killed runs: kill -9 at random iterations, resume, and the final checkpoint
# (and its occupancy grid) is byte-identical to an uninterrupted run's; a
# truncated or corrupted newest checkpoint is set aside (*.corrupt) and the
# previous one is used, again reaching the same final bytes.
# Hash backbone with DSK (demo config, shrunk so that a run takes seconds), the
# occupancy grid updated every 4 iterations from iteration 8, so every resume
# point depends on the grid saved beside its checkpoint (ckpt_N.occ).
# usage: bash cli_kill_resume.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_kill_resume.XXXXXX")
PID=
trap '[ -n "$PID" ] && kill -9 $PID 2>/dev/null; rm -rf "$TMP"' EXIT
# bit-identity holds for a fixed thread count
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

CFG=$SRC/configs/demo_room1_motion.txt
SCENE=$SRC/demo/room1_motion
E=demo_room1_motion
SMALL="--N_rand 64 --hash_log2_size 10 --hash_levels 4 --prop_samples 0 --march_step 0.03125 --density_hidden 16 --color_hidden 16
       --kernel_num_hidden 1 --kernel_num_wide 16 --kernel_img_embed 8 --occ_res 16 --occ_warmup 8 --occ_update_every 4
       --llffhold 100 --i_print 1 --i_testset 1000"
RUN="--N_iters 60 --kernel_start_iter 20 --i_weights 10"
args() { echo --config "$CFG" --datadir "$SCENE" --basedir "$1" $SMALL $RUN; }

"$BIN" train $(args "$TMP/full") >"$TMP/full.out" 2>"$TMP/full.err" ||
    { fail "uninterrupted run: exit status $?: $(head -c 300 "$TMP/full.err")"; exit 1; }
REF=$TMP/full/$E
[ -s "$REF/ckpt_000060.bin" ] && [ -s "$REF/ckpt_000060.occ" ] || { fail "no ckpt_000060.bin/.occ"; exit 1; }
[ -e "$REF/ckpt_000040.bin" ] && fail "more than two checkpoints kept"
[ -e "$REF/ckpt_000040.occ" ] && fail "the grid of a pruned checkpoint was kept"

# kill -9 once the run has printed iteration $1 (a little after it, at a random moment)
kill_at() {
    local base=$1 target=$2 log=$3
    "$BIN" train $(args "$base") >"$TMP/$log.out" 2>"$TMP/$log.err" &
    PID=$!
    while kill -0 $PID 2>/dev/null; do
        if grep -q "^\[TRAIN\] Iter: $target " "$TMP/$log.out" 2>/dev/null; then
            sleep "0.0$((RANDOM % 10))"
            kill -9 $PID 2>/dev/null
            break
        fi
        sleep 0.01
    done
    wait $PID 2>/dev/null
    local rc=$?
    PID=
    return $rc
}

KILLS=""
MID=0 # kills that landed between two checkpoints
for trial in 1 2 3; do
    B=$TMP/killed$trial
    # one or two kills per trial, at random iterations after the first checkpoint
    t1=$((11 + RANDOM % 30))
    t2=$((t1 + 1 + RANDOM % (48 - t1)))
    landed=""
    for t in $t1 $t2; do
        [ $trial -eq 1 ] && [ $t = $t2 ] && continue # trial 1: one kill only
        kill_at "$B" $t k$trial.$t
        rc=$?
        last=$(grep -o '^\[TRAIN\] Iter: [0-9]*' "$TMP/k$trial.$t.out" | tail -1 | awk '{print $3}')
        if [ $rc -ne 137 ]; then
            echo "     (trial $trial: the run ended before the kill at $t landed: status $rc)"
            continue
        fi
        KILLS="$KILLS ${last:-?}"
        [ "${last:-60}" -lt 60 ] && [ $((last % 10)) -ne 0 ] && MID=$((MID + 1))
        landed="$landed${landed:+, }${last:-?}"
    done
    "$BIN" train $(args "$B") >"$TMP/r$trial.out" 2>"$TMP/r$trial.err" ||
        { fail "trial $trial: resume: exit status $?: $(head -c 300 "$TMP/r$trial.err")"; continue; }
    from=$(grep -o 'Resuming from .*(iteration [0-9]*)' "$TMP/r$trial.out" | grep -o '[0-9]*)$' | tr -d ')')
    grep -q 'rebuilt from the densities' "$TMP/r$trial.out" && fail "trial $trial: grid rebuilt instead of loaded"
    if cmp -s "$REF/ckpt_000060.bin" "$B/$E/ckpt_000060.bin" && cmp -s "$REF/ckpt_000060.occ" "$B/$E/ckpt_000060.occ"; then
        ok "trial $trial: killed (-9) after iteration(s) ${landed:-none}, last resume from iteration ${from:-none}: final checkpoint and grid identical"
    else
        fail "trial $trial: killed after iteration(s) $landed, last resume from ${from:-none}: final checkpoint differs from the uninterrupted run"
    fi
    ls "$B/$E" | grep -q '\.tmp$' && fail "trial $trial: .tmp files left after the resumed run finished"
done
echo "     kills landed after iterations:$KILLS ($MID between checkpoints)"
[ $MID -eq 0 ] && echo "     (no kill landed between checkpoints: this machine ran the steps faster than the polling)"

# --- a truncated newest checkpoint: set aside, the previous one used -------
C=$TMP/corrupt
mkdir -p "$C"
cp -r "$REF" "$C/$E"
rm -f "$C/$E"/testset_* -r
sz=$(stat -c %s "$C/$E/ckpt_000060.bin")
head -c $((sz / 2)) "$REF/ckpt_000060.bin" >"$C/$E/ckpt_000060.bin"
"$BIN" train $(args "$C") >"$TMP/c.out" 2>"$TMP/c.err"
rc=$?
[ $rc -eq 0 ] || fail "resume past a truncated checkpoint: exit status $rc: $(head -c 300 "$TMP/c.err")"
[ "$(grep -c 'ckpt_000060.bin' "$TMP/c.err")" -eq 1 ] && grep -q 'checksum mismatch.*ckpt_000060.bin.corrupt' "$TMP/c.err" ||
    fail "truncated checkpoint: expected one line naming it and its .corrupt name: $(cat "$TMP/c.err")"
grep -q 'Resuming from .*ckpt_000050.bin (iteration 50)' "$TMP/c.out" || fail "did not resume from ckpt_000050.bin"
[ -f "$C/$E/ckpt_000060.bin.corrupt" ] || fail "the truncated checkpoint was not kept as ckpt_000060.bin.corrupt"
cmp -s "$REF/ckpt_000060.bin" "$C/$E/ckpt_000060.bin" || fail "after a truncated newest checkpoint: final checkpoint differs"
[ $FAILS -eq 0 ] && ok "truncated newest checkpoint: $(cat "$TMP/c.err")"

# --- one flipped byte in the middle: the same --------------------------------
cp "$REF/ckpt_000060.bin" "$C/$E/ckpt_000060.bin"
rm -f "$C/$E/ckpt_000060.bin.corrupt"
printf '\x5a' | dd of="$C/$E/ckpt_000060.bin" bs=1 seek=$((sz / 3)) conv=notrunc 2>/dev/null
"$BIN" train $(args "$C") --N_iters 70 >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
[ $rc -eq 0 ] && grep -q 'Resuming from .*(iteration 50)' "$TMP/f.out" && [ -f "$C/$E/ckpt_000060.bin.corrupt" ] ||
    fail "flipped byte: status $rc, expected a resume from 50 and a .corrupt file: $(cat "$TMP/f.err")"
# --- a corrupt grid makes its checkpoint pair unusable ----------------------
cp -r "$REF" "$TMP/occbad"
printf '\x01' | dd of="$TMP/occbad/ckpt_000060.occ" bs=1 seek=5000 conv=notrunc 2>/dev/null
mkdir -p "$TMP/ob" && mv "$TMP/occbad" "$TMP/ob/$E" && rm -rf "$TMP/ob/$E"/testset_*
"$BIN" train $(args "$TMP/ob") >"$TMP/o.out" 2>"$TMP/o.err"
grep -q 'Resuming from .*(iteration 50)' "$TMP/o.out" && cmp -s "$REF/ckpt_000060.bin" "$TMP/ob/$E/ckpt_000060.bin" ||
    fail "corrupt ckpt_000060.occ: expected a resume from 50 reaching the same final checkpoint: $(cat "$TMP/o.err")"

# --- another occ_res: a changed setting, not damage --------------------------
# (before: both pairs renamed *.corrupt and training started over from 0)
cp -r "$REF" "$TMP/or" && rm -rf "$TMP/or"/testset_* && mkdir -p "$TMP/orb" && mv "$TMP/or" "$TMP/orb/$E"
cp -r "$TMP/orb/$E" "$TMP/or_before"
for cmd in train render; do
    "$BIN" $cmd $(args "$TMP/orb") --occ_res 32 >"$TMP/or.out" 2>"$TMP/or.err"
    rc=$?
    [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/or.err")" -eq 1 ] &&
        grep -q 'ckpt_000060.occ: the occupancy grid was saved with occ_res 16, this run has occ_res 32' "$TMP/or.err" &&
        diff -r "$TMP/or_before" "$TMP/orb/$E" >/dev/null ||
        fail "$cmd with another occ_res: status $rc (want 2, one line, nothing renamed or written): $(cat "$TMP/or.err")"
done
[ $FAILS -eq 0 ] && ok "another occ_res: exit 2, nothing renamed: $(cat "$TMP/or.err")"
# with the proposal sampler the grid is unused (a note says occ_res is ignored): it resumes
P="--prop_samples 16 --prop_fine 8 --N_iters 20"
"$BIN" train $(args "$TMP/op") $P >"$TMP/op.out" 2>"$TMP/op.err" || fail "proposal run: $(head -c 300 "$TMP/op.err")"
"$BIN" train $(args "$TMP/op") $P --N_iters 30 --occ_res 32 >"$TMP/op2.out" 2>"$TMP/op2.err" &&
    grep -q 'Resuming from .*(iteration 20)' "$TMP/op2.out" && [ -s "$TMP/op/$E/ckpt_000030.bin" ] &&
    ok "proposal sampler, another occ_res: resumed" ||
    fail "proposal sampler, another occ_res: expected a resume from 20: $(head -c 300 "$TMP/op2.err")"

# --- render: the grid saved beside the checkpoint, and the same fallback -----
# (read-only: a corrupt newest checkpoint is reported and passed over, not renamed)
R=$TMP/rend
mkdir -p "$R" && cp -r "$REF" "$R/$E"
"$BIN" render $(args "$R") --test >"$TMP/r.out" 2>"$TMP/r.err" || fail "render --test: $(head -c 300 "$TMP/r.err")"
T=$(ls -d "$R/$E"/testset_000060 2>/dev/null)
[ -n "$T" ] && cmp -s "$T/000.png" "$R/$E/renderonly_test_000060/000.png" ||
    fail "render --test from ckpt_000060 differs from the run's own test render (grid not the saved one?)"
head -c $((sz / 2)) "$REF/ckpt_000060.bin" >"$R/$E/ckpt_000060.bin"
"$BIN" render $(args "$R") --test >"$TMP/r2.out" 2>"$TMP/r2.err"
rc=$?
[ $rc -eq 0 ] && grep -q 'ckpt_000060.bin: checksum mismatch.*; using .*ckpt_000050.bin$' "$TMP/r2.err" &&
    [ -d "$R/$E/renderonly_test_000050" ] && [ -f "$R/$E/ckpt_000060.bin" ] && [ ! -e "$R/$E/ckpt_000060.bin.corrupt" ] ||
    fail "render past a truncated checkpoint: status $rc, expected ckpt_000050 used and nothing renamed: $(cat "$TMP/r2.err")"
[ $FAILS -eq 0 ] && ok "render: same pixels as training's test render; truncated newest passed over: $(cat "$TMP/r2.err")"

cli_finish
