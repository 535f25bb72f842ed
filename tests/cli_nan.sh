# Numerical health: a NaN injected into the gradient (test hook
# DN_INJECT_NAN=<iteration>[:<count>[:<tensor>]]) skips the step with a message
# naming the tensor; 5 in a row restore the last checkpoint and stop with exit
# status 3, naming the iteration and the tensor; the checkpoint on disk stays
# the last good one and resumes.
# usage: bash cli_nan.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_nan.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
unset DN_INJECT_NAN
. "$SRC/tests/lib/cli_common.sh"

tiny_mlp 10
T=mlp_fine.pts_linears.1.weight

# --- two poisoned steps: skipped, the run goes on ------------------------------
DN_INJECT_NAN=12:2:$T "$BIN" train $(args "$TMP/two") --N_iters 20 >"$TMP/two.out" 2>"$TMP/two.err"
rc=$?
[ $rc -eq 0 ] || fail "two poisoned steps: exit status $rc: $(head -c 300 "$TMP/two.err")"
exp="$TMP/two/$E: iteration 12: non-finite gradient in $T; step skipped
$TMP/two/$E: iteration 13: non-finite gradient in $T; step skipped"
[ "$(cat "$TMP/two.err")" = "$exp" ] || fail "two poisoned steps: stderr is '$(cat "$TMP/two.err")'"
[ -s "$TMP/two/$E/ckpt_000020.bin" ] || fail "two poisoned steps: no ckpt_000020.bin"
grep -q '^\[TRAIN\] Iter: 20 Loss: [0-9]' "$TMP/two.out" || fail "two poisoned steps: no finite loss at iteration 20"
"$BIN" train $(args "$TMP/clean") --N_iters 20 >/dev/null 2>&1
cmp -s "$TMP/clean/$E/ckpt_000020.bin" "$TMP/two/$E/ckpt_000020.bin" &&
    fail "two skipped steps give the same checkpoint as none skipped (the poison had no effect?)"
[ $FAILS -eq 0 ] && ok "two poisoned steps skipped with a message naming $T; training went on"

# --- five in a row: restore, stop, exit 3 ------------------------------------
DN_INJECT_NAN=25:5:$T "$BIN" train $(args "$TMP/five") --N_iters 40 >"$TMP/five.out" 2>"$TMP/five.err"
rc=$?
[ $rc -eq 3 ] || fail "five poisoned steps: exit status $rc, expected 3"
[ "$(grep -c 'step skipped' "$TMP/five.err")" -eq 5 ] || fail "five poisoned steps: expected 5 'step skipped' lines"
last=$(tail -1 "$TMP/five.err")
echo "$last" | grep -q "iteration 29: 5 consecutive steps with non-finite values (last: the gradient of $T); restored .*ckpt_000020.bin (iteration 20); stopped" ||
    fail "five poisoned steps: last line '$last'"
[ -e "$TMP/five/$E/ckpt_000030.bin" ] && fail "five poisoned steps: a checkpoint after the failure was written"
grep -q '^\[TRAIN\] Iter: 3[0-9]' "$TMP/five.out" && fail "five poisoned steps: training went on after the stop"
# the checkpoint left is the good one: resuming without the poison finishes
"$BIN" train $(args "$TMP/five") --N_iters 30 >"$TMP/five.r.out" 2>"$TMP/five.r.err"
rc=$?
[ $rc -eq 0 ] && grep -q 'Resuming from .*ckpt_000020.bin (iteration 20)' "$TMP/five.r.out" ||
    fail "resume after the stop: status $rc: $(head -c 300 "$TMP/five.r.err")"
cmp -s "$TMP/five/$E/ckpt_000020.bin" "$TMP/clean/$E/ckpt_000020.bin" ||
    fail "the checkpoint left after the stop is not the unpoisoned run's ckpt_000020.bin"
[ $FAILS -eq 0 ] && ok "five poisoned steps: exit 3: $last"

# --- the default tensor (the first), a non-finite loss counts too ------------
DN_INJECT_NAN=3 "$BIN" train $(args "$TMP/def") --N_iters 4 >/dev/null 2>"$TMP/def.err"
rc=$?
[ $rc -eq 0 ] && grep -q 'iteration 3: non-finite gradient in kernelsnet\.' "$TMP/def.err" ||
    fail "DN_INJECT_NAN=3: status $rc: $(cat "$TMP/def.err")"

# --- malformed hook: one line, exit 2 ----------------------------------------
for bad in "x" "3:0" "3:2:no_such_tensor" "0"; do
    DN_INJECT_NAN=$bad "$BIN" train $(args "$TMP/bad") --N_iters 2 >/dev/null 2>"$TMP/bad.err"
    rc=$?
    [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/bad.err")" -eq 1 ] && grep -q "DN_INJECT_NAN=$bad" "$TMP/bad.err" ||
        fail "DN_INJECT_NAN=$bad: status $rc: $(cat "$TMP/bad.err")"
done

cli_finish
