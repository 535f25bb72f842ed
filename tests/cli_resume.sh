# Resume and determinism: 6 then 3 more iterations give the same checkpoint,
# byte for byte, as 9 in one run; the same seed twice gives the same
# checkpoint, another seed a different one.
# usage: bash cli_resume.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_resume.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
# Bit-identity holds for a fixed OpenMP thread count (the MLP backward sums
# per-thread partial gradients); one thread is also the fastest on 2 shared cores.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

CFG=$SRC/configs/demo_room1_motion_mlp.txt
SCENE=$SRC/demo/room1_motion
# llffhold 100: only view 0 is held out, so each (final) test render is one view.
# kernel_start_iter 2: the DSK is on from iteration 2, across the resume point.
TINY="--N_rand 32 --N_samples 4 --N_importance 4 --netdepth 2 --netdepth_fine 2 --netwidth 16 --netwidth_fine 16
      --kernel_num_hidden 1 --kernel_num_wide 16 --kernel_start_iter 2 --llffhold 100 --i_print 1 --i_weights 3"
train() { # train BASEDIR LOG ARGS...
    local base=$1 log=$2
    shift 2
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$base" $TINY "$@" >"$TMP/$log.out" 2>"$TMP/$log.err"
    local rc=$?
    [ $rc -eq 0 ] || { fail "train $* ($log): exit status $rc: $(head -c 300 "$TMP/$log.err")"; cat "$TMP/$log.out"; }
    return $rc
}
E=demo_room1_motion_mlp
newest_iter() { basename "$(ls "$1"/ckpt_*.bin | tail -1)" .bin | sed 's/^ckpt_0*//'; } # newest_iter DIR
drop_rows() { # drop_rows FILE N: the last N lines go
    head -n "$(($(wc -l <"$1") - $2))" "$1" >"$TMP/q.csv" && mv "$TMP/q.csv" "$1"
}

train "$TMP/full" full --N_iters 9 || exit 1
train "$TMP/split" first --N_iters 6 || exit 1
[ -f "$TMP/split/$E/ckpt_000006.bin" ] || fail "first run did not save ckpt_000006.bin"
cp "$TMP/split/$E/config.txt" "$TMP/config_6.txt"
cp "$TMP/split/$E/ckpt_000006.bin" "$TMP/ft6.bin"
train "$TMP/split" second --N_iters 9 || exit 1

# the second run says where it resumes and runs 7..9 only
grep -q 'Resum.*iteration 6' "$TMP/second.out" || fail "second run does not say it resumes from iteration 6"
its=$(grep -o '^\[TRAIN\] Iter: [0-9]*' "$TMP/second.out" | awk '{printf "%s ", $3}')
[ "$its" = "7 8 9 " ] || fail "second run printed iterations '$its', expected '7 8 9 '"
grep -q 'Test views at iteration 9' "$TMP/second.out" || fail "second run did not end at iteration 9"
[ -f "$TMP/split/$E/ckpt_000009.bin" ] || fail "second run did not save ckpt_000009.bin"
# the same loss printed at each iteration
for i in 7 8 9; do
    a=$(grep "^\[TRAIN\] Iter: $i " "$TMP/full.out" | awk '{print $5, $7}')
    b=$(grep "^\[TRAIN\] Iter: $i " "$TMP/second.out" | awk '{print $5, $7}')
    [ -n "$a" ] && [ "$a" = "$b" ] || fail "iteration $i: loss/PSNR '$b' after resume, '$a' uninterrupted"
done
if cmp "$TMP/full/$E/ckpt_000009.bin" "$TMP/split/$E/ckpt_000009.bin"; then
    ok "6 + 3 resumed iterations give the checkpoint of 9 uninterrupted, byte for byte"
else
    fail "resumed 6+3 and uninterrupted 9 give different ckpt_000009.bin"
fi
cmp -s "$TMP/full/$E/testset_000009/000.png" "$TMP/split/$E/testset_000009/000.png" ||
    fail "test render at 9 differs between resumed and uninterrupted runs"

# ft_path (published: the checkpoint to start from): a new experiment starts
# there and reaches the same bytes; rerun, it resumes its own newest checkpoint
train "$TMP/ft" ft --N_iters 9 --ft_path "$TMP/ft6.bin" || exit 1
grep -q "Resuming from $TMP/ft6.bin (iteration 6)" "$TMP/ft.out" || fail "ft_path: no 'Resuming from ft6.bin (iteration 6)'"
cmp -s "$TMP/full/$E/ckpt_000009.bin" "$TMP/ft/$E/ckpt_000009.bin" || fail "ft_path 6 + 3 iterations differ from 9 uninterrupted"
train "$TMP/ft" ft2 --N_iters 12 --ft_path "$TMP/ft6.bin" || exit 1
grep -q "Resuming from .*/ckpt_000009.bin (iteration 9)" "$TMP/ft2.out" && grep -q "ft_path .* is used only to start" "$TMP/ft2.out" ||
    fail "ft_path with checkpoints in the folder: expected a resume from its own ckpt_000009.bin and a note"
"$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$TMP/ft" $TINY --test --ft_path "$TMP/ft6.bin" >"$TMP/r.out" 2>&1 &&
    [ -d "$TMP/ft/$E/renderonly_test_000006" ] || fail "render --ft_path did not render from iteration 6: $(tail -3 "$TMP/r.out")"
"$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$TMP/ft" $TINY --test --ft_path "$TMP/nope.bin" >/dev/null 2>"$TMP/r.err"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/r.err")" -eq 1 ] && grep -q "nope.bin" "$TMP/r.err" ||
    fail "render --ft_path of a missing file: status $rc: $(cat "$TMP/r.err")"
[ $FAILS -eq 0 ] && ok "ft_path starts a new experiment from a checkpoint (same bytes), render --ft_path renders it"

# same seed again: identical; another seed: different
train "$TMP/again" again --N_iters 9 || exit 1
cmp "$TMP/full/$E/ckpt_000009.bin" "$TMP/again/$E/ckpt_000009.bin" && ok "same seed twice: identical checkpoints" ||
    fail "same seed twice gives different checkpoints"
train "$TMP/seed1" seed1 --N_iters 9 --seed 1 || exit 1
cmp -s "$TMP/full/$E/ckpt_000009.bin" "$TMP/seed1/$E/ckpt_000009.bin" && fail "seed 0 and seed 1 give identical checkpoints"

# already at N_iters: nothing to do, checkpoint untouched
cp "$TMP/split/$E/ckpt_000009.bin" "$TMP/ck9.bin"
train "$TMP/split" third --N_iters 9 || exit 1
grep -q '^\[TRAIN\]' "$TMP/third.out" && fail "run at N_iters == checkpoint step trained again"
cmp -s "$TMP/ck9.bin" "$TMP/split/$E/ckpt_000009.bin" || fail "run at N_iters == checkpoint step changed the checkpoint"
# a run stopped on its last step (Ctrl-C) saved it without the final test views:
# the rerun renders them (the same pixels), without training or saving
mv "$TMP/split/$E/testset_000009" "$TMP/testset_9_before"
train "$TMP/split" fourth --N_iters 9 || exit 1
grep -q '^\[TRAIN\]' "$TMP/fourth.out" && fail "rerun at N_iters without test views trained again"
cmp -s "$TMP/testset_9_before/000.png" "$TMP/split/$E/testset_000009/000.png" ||
    fail "rerun at N_iters did not render the missing test views (or other pixels): $(tail -3 "$TMP/fourth.out")"
cmp -s "$TMP/ck9.bin" "$TMP/split/$E/ckpt_000009.bin" || fail "rerun for the test views changed the checkpoint"

# --time_budget is the run's total: the checkpoint keeps the seconds trained, so
# a rerun of a finished budget trains nothing, and a larger budget goes on from
# the checkpoint's seconds (the learning-rate schedule with it) instead of
# starting the clock, and the schedules that follow it, again at 0
# CPU time: one thread, so a busy CI machine does not stretch the budget's last step
TB="--N_iters 1000000 --i_testset 1000000 --i_weights 1000000 --budget_clock cpu --eval_minutes 0.004"
train "$TMP/tb" tb1 $TB --time_budget 0.01 || exit 1
grep -q 'Time budget of 0.01 minutes reached at iteration' "$TMP/tb1.out" || fail "time budget run: no 'Time budget ... reached'"
ckb=$(ls "$TMP/tb/$E"/ckpt_*.bin | tail -1)
n1=$(basename "$ckb" .bin | sed 's/^ckpt_0*//')
s1=$(tail -n 1 "$TMP/tb/$E/train_log.csv" | cut -d, -f2)
cp "$ckb" "$TMP/tb_ck.bin"
train "$TMP/tb" tb2 $TB --time_budget 0.01 || exit 1
grep -q '^\[TRAIN\]' "$TMP/tb2.out" && fail "rerun of a spent time budget trained again"
grep -q "Time budget of 0.01 minutes already spent" "$TMP/tb2.out" && grep -q "Resuming from .*(iteration $n1, 0\.0[12] of the 0.01 minutes of --time_budget spent)" "$TMP/tb2.out" || fail "rerun of a spent time budget: no 'already spent': $(tail -2 "$TMP/tb2.out")"
cmp -s "$TMP/tb_ck.bin" "$ckb" || fail "rerun of a spent time budget changed its checkpoint"
# rows of a run killed after its checkpoint: the resume drops them
echo "0.5,$((n1 + 7)),1,1" >>"$TMP/tb/$E/quality.csv"
train "$TMP/tb" tb3 $TB --time_budget 0.02 || exit 1
awk -F, -v n="$n1" 'NR > 1 && $2 == n + 7 && $3 == 1 {bad = 1} NR > 2 && $1 < prev {bad = 1} {prev = $1}
    END {exit bad || NR < 5}' "$TMP/tb/$E/quality.csv" ||
    fail "a larger time budget: quality.csv keeps a row past the checkpoint or its minutes go back: $(tr '\n' ' ' <"$TMP/tb/$E/quality.csv")"
awk -F, -v n="$n1" '$2 == n + 1 {bad = 1} END {exit bad}' "$TMP/tb/$E/quality.csv" ||
    fail "a larger time budget: an evaluation at the resume's first iteration, though none was missed"
first=$(grep -o '^\[TRAIN\] Iter: [0-9]*' "$TMP/tb3.out" | head -n 1 | awk '{print $3}')
[ "$first" = "$((n1 + 1))" ] || fail "a larger time budget: first iteration '$first', expected $((n1 + 1))"
s3=$(awk -F, -v n="$n1" '$1 == n + 1 {print $2}' "$TMP/tb/$E/train_log.csv")
s9=$(tail -n 1 "$TMP/tb/$E/train_log.csv" | cut -d, -f2)
awk -v a="$s1" -v b="$s3" -v c="$s9" 'BEGIN {exit !(a >= 0.6 && b >= a && c >= 1.2 && c - b < 1.0)}' ||
    fail "a larger time budget: train_seconds $s1 at iteration $n1, '$s3' after the resume, $s9 at the end (expected a continued clock, 0.6 s then up to 1.2 s)"
[ $FAILS -eq 0 ] && ok "time budget: a spent budget trains nothing, a larger one goes on from the checkpoint's seconds ($s1 -> $s9 s)"
# an interrupt on the step that crossed an evaluation time saves before that
# evaluation: as if so, the last two rows (the final one and the last evaluation)
# go, and the resume evaluates on its first step, then at the next times
n3=$(newest_iter "$TMP/tb/$E")
drop_rows "$TMP/tb/$E/quality.csv" 2
train "$TMP/tb" tb4 $TB --time_budget 0.03 || exit 1
awk -F, -v n="$n3" 'NR > 1 && $2 == n + 1 {made = 1} NR > 1 && $2 > n + 1 {later++; if (later == 1 && $1 < 0.024) bad = 1}
    END {exit !(made && later >= 2 && !bad)}' "$TMP/tb/$E/quality.csv" ||
    fail "a missed evaluation: not one row at the resume's first iteration $((n3 + 1)), then two from 0.024 minutes: $(tr '\n' ' ' <"$TMP/tb/$E/quality.csv")"
# ... and an interrupt on the step that spent the budget: the rerun renders the
# test views that run left out, and writes the run's last row
n4=$(newest_iter "$TMP/tb/$E")
drop_rows "$TMP/tb/$E/quality.csv" 1
rows=$(wc -l <"$TMP/tb/$E/quality.csv")
rm -rf "$TMP/tb/$E/testset_$(printf %06d "$n4")"
train "$TMP/tb" tb5 $TB --time_budget 0.03 || exit 1
tail -n 1 "$TMP/tb/$E/quality.csv" | awk -F, -v n="$n4" '{exit !($2 == n && $1 >= 0.03)}' &&
    [ "$(wc -l <"$TMP/tb/$E/quality.csv")" -eq $((rows + 1)) ] ||
    fail "a spent budget's missing test views: no last row at iteration $n4 from 0.03 minutes: $(tr '\n' ' ' <"$TMP/tb/$E/quality.csv")"
# the test views gone but their row kept: rendered again, no second row
rm -rf "$TMP/tb/$E/testset_$(printf %06d "$n4")"
train "$TMP/tb" tb6 $TB --time_budget 0.03 || exit 1
[ "$(wc -l <"$TMP/tb/$E/quality.csv")" -eq $((rows + 1)) ] && [ -e "$TMP/tb/$E/testset_$(printf %06d "$n4")/000.png" ] ||
    fail "test views rendered again for a kept row: not rendered, or a second row: $(tr '\n' ' ' <"$TMP/tb/$E/quality.csv")"
[ $FAILS -eq 0 ] && ok "a missed evaluation is made up on the resume's first step (iteration $((n3 + 1))), a spent budget's last row with its test views"

# the budget's clock is kept beside the checkpoints: a resume without
# --budget_clock goes on counting CPU seconds (the tb runs above), one with
# --budget_clock wall says that the rest counts wall seconds
[ "$(cat "$TMP/tb/$E/budget_clock.txt" 2>/dev/null)" = cpu ] || fail "budget_clock.txt of a --budget_clock cpu run: '$(cat "$TMP/tb/$E/budget_clock.txt" 2>/dev/null)'"
grep -q '^Note: the time budget goes on' "$TMP/tb2.out" "$TMP/tb6.out" && fail "a resume with the same --budget_clock printed the clock note"
TBW=$(echo "$TB" | sed 's/ --budget_clock cpu//')
train "$TMP/tb" tb7 $TBW --time_budget 0.04 || exit 1
grep -q '^Note: training time goes on being counted as CPU time, as the run.s first 0\.0[34] minutes were (budget_clock.txt); --budget_clock wall counts the rest otherwise$' "$TMP/tb7.out" &&
    [ "$(cat "$TMP/tb/$E/budget_clock.txt")" = cpu ] || fail "a resume without --budget_clock: no note that it goes on counting CPU time: $(grep Note "$TMP/tb7.out")"
# ... also without --time_budget (the checkpoints keep counting the seconds)
n7=$(newest_iter "$TMP/tb/$E")
train "$TMP/tb" tb7b --i_testset 1000000 --i_weights 1000000 --N_iters $((n7 + 2)) || exit 1
grep -q '^Note: training time goes on being counted as CPU time' "$TMP/tb7b.out" && [ -f "$TMP/tb/$E/ckpt_$(printf %06d $((n7 + 2))).bin" ] ||
    fail "a resume without --time_budget or --budget_clock: no note that it goes on counting CPU time: $(grep Note "$TMP/tb7b.out")"
train "$TMP/tb" tb8 $TBW --budget_clock wall --time_budget 0.06 || exit 1
grep -q '^Note: the run.s first 0\.0[45] minutes were counted as CPU time (budget_clock.txt), the rest as wall time (--budget_clock wall)$' "$TMP/tb8.out" &&
    [ "$(cat "$TMP/tb/$E/budget_clock.txt")" = wall ] || fail "a resume with --budget_clock wall: no note, or budget_clock.txt not wall: $(grep Note "$TMP/tb8.out")"
[ $FAILS -eq 0 ] && ok "the budget's clock goes on across a resume without --budget_clock; with another one a note says so"

# a checkpoint whose place in the data order lies past a smaller pool (llffhold
# 100: 33 training views, then 2: 17): a new epoch starts, with a note
SMALL="--N_samples 2 --N_importance 0 --netdepth 1 --netdepth_fine 1 --netwidth 8 --netwidth_fine 8 --multires 2
       --multires_views 1 --N_rand 65536 --kernel_type none --i_testset 1000 --i_video 1000 --i_weights 1000"
"$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$TMP/pool" $SMALL --llffhold 100 --N_iters 9 >"$TMP/pool1.out" 2>&1 &&
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$TMP/pool" $SMALL --llffhold 2 --N_iters 10 >"$TMP/pool2.out" 2>&1 &&
    grep -q "ckpt_000009.bin's place in the data order (pixel 589824) is past this scene's pool of 499800 pixels" "$TMP/pool2.out" &&
    [ -f "$TMP/pool/$E/ckpt_000010.bin" ] && ok "a data order past a smaller pool: a new epoch starts" ||
    fail "a data order past a smaller pool: $(tail -n 3 "$TMP/pool2.out" "$TMP/pool1.out")"

# resume with other model settings: exit 2, one line naming the checkpoint,
# and config.txt still the one that matches the checkpoints
cp "$TMP/split/$E/config.txt" "$TMP/config_9.txt"
"$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$TMP/split" $TINY --N_iters 12 --netwidth 32 \
    >"$TMP/bad.out" 2>"$TMP/bad.err"
rc=$?
[ $rc -eq 2 ] || fail "resume with another netwidth: exit status $rc, expected 2"
[ "$(wc -l <"$TMP/bad.err")" -eq 1 ] && grep -q "ckpt_000009.bin" "$TMP/bad.err" ||
    fail "resume with another netwidth: stderr should be one line naming the checkpoint: $(cat "$TMP/bad.err")"
cmp -s "$TMP/config_9.txt" "$TMP/split/$E/config.txt" || fail "a failed resume rewrote config.txt"
[ -e "$TMP/split/$E/ckpt_000012.bin" ] && fail "a failed resume wrote a checkpoint"
[ $FAILS -eq 0 ] && ok "resume with another netwidth fails cleanly: $(cat "$TMP/bad.err")"

cli_finish
