# Shared by the tests/cli_*.sh scripts (sourced after BIN and SRC are set; not
# itself a test: only tests/cli_*.sh become ctest entries).
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }
ok() { echo "ok   $*"; }

# Exit status 1 after any fail(), with a count; otherwise "NAME: all passed".
cli_finish() {
    local name
    name=$(basename "$0" .sh)
    if [ $FAILS -ne 0 ]; then
        echo "$name: $FAILS failure(s)"
        exit 1
    fi
    echo "$name: all passed"
}

# Whether file $1 holds exactly one line (a one-line error on stderr).
cli_one_line() { [ "$(wc -l <"$1")" -eq 1 ]; }

# Seconds since $1 (a `date +%s.%N`), one decimal.
since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }
# WIDTHxHEIGHT of a PNG, from its IHDR chunk.
png_size() { od -An -tu1 -j16 -N8 "$1" | awk '{printf "%dx%d", $1*16777216+$2*65536+$3*256+$4, $5*16777216+$6*65536+$7*256+$8}'; }

# The demo scene with a tiny mlp model (a run of tens of iterations takes
# seconds): sets CFG, SCENE, E and TINY; $1: i_weights. args BASEDIR prints
# the train/render arguments.
tiny_mlp() {
    CFG=$SRC/configs/demo_room1_motion_mlp.txt
    SCENE=$SRC/demo/room1_motion
    E=demo_room1_motion_mlp
    TINY="--N_rand 32 --N_samples 4 --N_importance 4 --netdepth 2 --netdepth_fine 2 --netwidth 16 --netwidth_fine 16
          --kernel_num_hidden 1 --kernel_num_wide 16 --kernel_start_iter 2 --llffhold 100 --i_print 1 --i_weights $1
          --i_testset 100000"
}
args() { echo --config "$CFG" --datadir "$SCENE" --basedir "$1" $TINY; }

# The demo scene with a tiny hash model and the DSK: sets CFG, SCENE, TINY, ARGS
# (train/render arguments with basedir $1) and EXP (the experiment folder).
tiny_hash() {
    CFG=$SRC/configs/demo_room1_motion.txt
    SCENE=$SRC/demo/room1_motion
    TINY="--hash_levels 4 --hash_log2_size 12 --hash_finest_res 64 --density_hidden 16 --color_hidden 16
          --prop_samples 0 --march_step 0.03125 --occ_warmup 2 --occ_update_every 2 --occ_res 16 --N_rand 32
          --kernel_num_hidden 1 --kernel_num_wide 16 --kernel_start_iter 2 --i_print 100 --i_testset 1000"
    ARGS="--config $CFG --datadir $SCENE --basedir $1 $TINY"
    EXP=$1/demo_room1_motion
}

# A python3 that imports numpy, printed: the one on PATH, else Debian's. python3-numpy
# installs for /usr/bin/python3, and a pyenv python3 first on PATH (as on CI) lacks it.
cli_numpy_python() {
    local p
    for p in python3 /usr/bin/python3; do
        "$p" -c 'import numpy' >/dev/null 2>&1 && { echo "$p"; return 0; }
    done
    return 1
}

# An optional tool, the shared data or DN_SLOW_TESTS=1 is missing: exit 77
# (ctest: "Skipped"). Under CI (CI=true) it is a failure instead, so that CI
# cannot pass while a test it ships did not run.
cli_skip() {
    if [ "${CI:-}" = true ]; then
        echo "FAIL (CI=true: not skipped): $*"
        exit 1
    fi
    echo "$*"
    exit 77
}
