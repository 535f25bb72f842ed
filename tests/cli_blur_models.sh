#!/usr/bin/env bash
# The physical blur models (kernel_type motion, defocus; motion with motion_refine_pose) end to end on both
# backbones with tiny networks: train, resume bit-identically (4 + 4 iterations
# give the checkpoint of 8; on hash with the coarse-to-fine levels part-way, so the
# resume and render restore them), render the test view, report; bad values of their
# keys: exit 2 with one line. Usage: cli_blur_models.sh BIN SRC
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_blur.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 # bit-identity holds for a fixed thread count
. "$SRC/tests/lib/cli_common.sh"
# a tiny hash field (also for the configs' own runs below)
HASHNET="--hash_levels 4 --hash_log2_size 12 --hash_finest_res 64 --density_hidden 16 --color_hidden 16 --prop_samples 0
         --march_step 0.03125 --occ_warmup 2 --occ_update_every 2 --occ_res 16"
HASH="--config $SRC/configs/demo_room1_motion.txt $HASHNET --hash_anneal_iters 12"
MLP="--config $SRC/configs/demo_room1_motion_mlp.txt --N_samples 4 --N_importance 4 --netdepth 2 --netdepth_fine 2
     --netwidth 16 --netwidth_fine 16"
COMMON="--datadir $SRC/demo/room1_motion --N_rand 32 --kernel_start_iter 2 --llffhold 100 --i_print 1 --i_weights 4
        --i_testset 1000 --motion_samples 3 --defocus_samples 3"
run() { # run BASEDIR LOG ARGS...
    local base=$1 log=$2
    shift 2
    "$BIN" train --basedir "$base" "$@" $COMMON >"$TMP/$log.out" 2>"$TMP/$log.err"
    local rc=$?
    [ $rc -eq 0 ] || fail "train $log: exit $rc: $(head -c 300 "$TMP/$log.err")"
    return $rc
}
# the proposal sampler (hash only): a tiny proposal field placing 8 samples
declare -A PROP_CASE=([hash]="motion:--motion_ctrl:2:--prop_samples:16:--prop_fine:8:--prop_levels:2:--prop_log2_size:10:--prop_finest_res:32" [mlp]="")
# shake patches (every second step from kernel_start_iter and, set here, half of the run: 6, 8; the split's first
# run stops before its start, as its progress is its own iteration / N_iters); one render pass on the mlp backbone
SHAKE0="motion:--motion_ctrl:4:--shake_patches:2:--shake_patch_size:4:--shake_exposures:3"
SHAKE="$SHAKE0:--shake_start_at:0.5"
# and once with the paths' shapes through the edge prediction (shake_edge, shake_edge_shape), in the float build
declare -A SHAKE_CASE=([hash]="$SHAKE $SHAKE:--shake_edge:0.5:--shake_edge_shape:1" [mlp]="$SHAKE:--N_importance:0")
for bb in hash mlp; do
    [ $bb = hash ] && B=$HASH E=demo_room1_motion || B=$MLP E=demo_room1_motion_mlp
    for k in "motion --motion_ctrl 2" "motion --motion_ctrl 4 --motion_refine_pose 1" "defocus" \
        "motion --motion_ctrl 6 --motion_jitter --jitter_loss paired" "defocus --defocus_param lens --jitter_loss paired" \
        "motion --motion_ctrl 2 --motion_jitter --blur_samples_late 5 --motion_gauge_prior 1e-4" "defocus --blur_samples_late 4" \
        "motion --motion_ctrl 5 --motion_path_prior 1e-7 --motion_gauge centroid" \
        ${PROP_CASE[$bb]} ${SHAKE_CASE[$bb]}; do
        k=${k//:/ }
        tag=$bb-$(echo "$k" | tr -d ' -')
        run "$TMP/$tag-full" "$tag-full" $B --kernel_type $k --N_iters 8 || continue
        # progress is iteration / N_iters: the first half of a late-samples split stops before its switch
        A_ARGS=
        case $k in *blur_samples_late*) A_ARGS="--blur_samples_late_at 1" ;; *shake_patches*) A_ARGS="--shake_start_at 1" ;; esac
        run "$TMP/$tag-split" "$tag-a" $B --kernel_type $k --N_iters 4 $A_ARGS || continue
        run "$TMP/$tag-split" "$tag-b" $B --kernel_type $k --N_iters 8 || continue
        grep -q "Resuming from" "$TMP/$tag-b.out" || fail "$tag: the second run did not resume"
        case $k in *blur_samples_late*) # half-way through 8 iterations: in the uninterrupted run and at the resume
            grep -q "^Iteration 5: [45] rays per pixel (was 3" "$TMP/$tag-full.out" &&
                grep -q "^Iteration 5: [45] rays per pixel (was 3" "$TMP/$tag-b.out" &&
                ! grep -q "rays per pixel (was" "$TMP/$tag-a.out" ||
                fail "$tag: blur_samples_late did not switch at iteration 5"
            grep -q "3 [a-z ]*(. from 0.5 of the run)" "$TMP/$tag-full/$E/report.html" ||
                fail "$tag: the report does not give the late samples" ;;
        esac
        grep -q "; ${k%% *}, " "$TMP/$tag-full.out" || fail "$tag: the header does not name the blur model"
        if cmp -s "$TMP/$tag-full/$E/ckpt_000008.bin" "$TMP/$tag-split/$E/ckpt_000008.bin"; then
            ok "$tag: 4 + 4 resumed iterations give the checkpoint of 8, byte for byte"
        else
            fail "$tag: resumed and uninterrupted runs differ"
        fi
        [ -f "$TMP/$tag-full/$E/testset_000008/000.png" ] && [ -f "$TMP/$tag-full/$E/report.html" ] ||
            fail "$tag: no test render or report"
        "$BIN" render --basedir "$TMP/$tag-full" $B --kernel_type $k $COMMON --test >"$TMP/r.out" 2>"$TMP/r.err" &&
            cmp -s "$TMP/$tag-full/$E/renderonly_test_000008/000.png" "$TMP/$tag-full/$E/testset_000008/000.png" ||
            fail "$tag: render --test does not reproduce the final test view: $(cat "$TMP/r.err")"
        # the kernel picture: 4 x 4 pixels x 3 rays, the paths' points in the image
        "$BIN" render --basedir "$TMP/$tag-full" $B --kernel_type $k $COMMON --kernels 1 --kernel_grid 4 \
            >"$TMP/k.out" 2>"$TMP/k.err"
        K=$TMP/$tag-full/$E/kernels_000008
        [ -f "$K/view_001.png" ] && [ "$(tail -n +2 "$K/view_001.csv" | wc -l)" -eq 48 ] &&
            awk -F, 'NR > 1 && ($4 < -50 || $4 > 260 || $5 < -50 || $5 > 190) {bad = 1} END {exit bad}' \
                "$K/view_001.csv" || fail "$tag: render --kernels 1: $(cat "$TMP/k.err")"
    done
done
# the edge prediction's run: in its report, and its last logged loss finite
ET=$TMP/hash-motionmotion_ctrl4shake_patches2shake_patch_size4shake_exposures3shake_start_at0.5shake_edge0.5shake_edge_shape1-full/demo_room1_motion
grep -q "shake patches.*the paths.* shapes through an unsharp mask of 0.5 (shake_edge)" "$ET/report.html" &&
    tail -n 1 "$ET/train_log.csv" | awk -F, '{exit !($3 + 0 > 0 && $3 + 0 < 1)}' &&
    ok "shake_edge 0.5, shake_edge_shape 1: trained (finite loss), the report says so" ||
    fail "shake_edge 0.5, shake_edge_shape 1: not in the report or no finite loss"
# the default shake_start_at (0.2) of 10 iterations, every step: the first shake step is iteration 3 (progress 2 / 10)
# (and a mask that fades out by 0.8 of the run: in the report)
run "$TMP/shake-late" shake-late $HASH --kernel_type ${SHAKE0//:/ } --shake_every 1 --N_iters 10 \
    --shake_edge 0.3 --shake_edge_end 0.8 &&
    { grep -q "^Iteration 3: shake-patch steps from here on (shake_start_at 0.2)" "$TMP/shake-late.out" &&
        grep -q "shake patches.*2 of 4 x 4 px every 1 steps from 0.2 of the run" "$TMP/shake-late/demo_room1_motion/report.html" &&
        grep -q "unsharp mask of 0.3 (shake_edge), fading to 0 by 0.8 of the run" "$TMP/shake-late/demo_room1_motion/report.html" &&
        ok "shake_start_at's default 0.2: the shake-patch steps start at iteration 3; the report says so (and the fade)" ||
        fail "shake_start_at 0.2: no start at iteration 3 or not in the report: $(grep -m1 "shake-patch" "$TMP/shake-late.out")"; }
# configs/handheld_shake.txt is configs/room1_motion.txt with the motion settings of its
# comments (the runs that README's figures come from), a finer proposal grid, the fading edge mask and 24 field samples
# per ray (64 at test time): the same key lines but the DSK's and
# the motion model's, and the same checkpoint, bit for bit, in a small run
hh_keys() { # the key lines of a config, without its name, data and DSK architecture, sorted
    grep -v -E '^[[:space:]]*(#|$)' "$1" | grep -v -E '^(expname|datadir|kernel_(type|ptnum|random_hwindow|random_mode|img_embed|rand_embed|spatial_embed|depth_embed|num_hidden|num_wide|shortcut|spatialvariant_trans))\b' | sort
}
{ hh_keys "$SRC/configs/room1_motion.txt" | grep -v '^prop_fine = '
    printf '%s\n' "kernel_type = motion" "motion_ctrl = 8" "motion_samples = 4" motion_jitter "shake_patches = 8" \
        "prop_finest_res = 256" "shake_edge = 0.4" "shake_edge_end = 0.6" "prop_fine = 24" "render_prop_fine = 64"; } |
    sort >"$TMP/hh_want" && grep -v -E '^[[:space:]]*(#|$)' "$SRC/configs/handheld_shake.txt" | grep -v -E '^(expname|datadir)\b' |
    sort | diff "$TMP/hh_want" - >"$TMP/hh_diff" &&
    ok "configs/handheld_shake.txt: room1_motion.txt's keys + kernel_type motion, ctrl 8, 4 + jitter, shake patches 8, proposal grid 256, the fading mask, 24 samples per ray (64 at test time)" ||
    fail "configs/handheld_shake.txt: its keys are not room1_motion.txt's + the motion settings: $(cat "$TMP/hh_diff")"
# (HASHNET marches: render_prop_fine, which needs the proposal sampler, back to 0)
TINYNET="$HASHNET --N_iters 10 --i_weights 10 --i_testset 1000
         --datadir $SRC/demo/room1_motion --factor 2 --N_rand 32 --kernel_start_iter 2 --llffhold 100 --render_prop_fine 0"
if ! "$BIN" train --config "$SRC/configs/room1_motion.txt" $TINYNET --kernel_type motion --motion_ctrl 8 \
    --motion_samples 4 --motion_jitter --shake_patches 8 --prop_finest_res 256 --shake_edge 0.4 --shake_edge_end 0.6 \
    --prop_fine 24 --basedir "$TMP/hh" --expname a >"$TMP/hh_a.out" 2>&1; then
    fail "room1_motion.txt with the motion settings: $(tail -n 1 "$TMP/hh_a.out")"
elif "$BIN" train --config "$SRC/configs/handheld_shake.txt" $TINYNET --basedir "$TMP/hh" --expname b \
    >"$TMP/hh_b.out" 2>&1 && grep -q "shake-patch steps from here on" "$TMP/hh_b.out" &&
    cmp -s "$TMP/hh/a/ckpt_000010.bin" "$TMP/hh/b/ckpt_000010.bin"; then
    ok "configs/handheld_shake.txt trains the checkpoint of room1_motion.txt + the motion settings"
else
    fail "configs/handheld_shake.txt: not room1_motion.txt + the motion settings: $(tail -n 1 "$TMP/hh_b.out")"
fi
bad() { # bad WANT ARGS...: exit 2, one line naming the key
    local want=$1
    shift
    "$BIN" train --basedir "$TMP/bad" ${BAD_BACKBONE:-$HASH} $COMMON --N_iters 2 "$@" >"$TMP/bad.out" 2>"$TMP/bad.err"
    local rc=$?
    if [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/bad.err")" -eq 1 ] && grep -q "$want" "$TMP/bad.err" && [ ! -d "$TMP/bad" ]; then
        ok "$* -> $(cat "$TMP/bad.err")"
    else
        fail "$*: status $rc, stderr: $(cat "$TMP/bad.err")"
    fi
}
bad motion_samples --kernel_type motion --motion_samples 0
bad motion_ctrl --kernel_type motion --motion_ctrl 3
bad motion_ctrl --kernel_type motion --motion_ctrl 17
bad defocus_samples --kernel_type defocus --defocus_samples 0
bad defocus_aperture_init --kernel_type defocus --defocus_aperture_init -0.1
bad defocus_param --kernel_type defocus --defocus_param thin
bad blur_lrate --kernel_type motion --blur_lrate 0
bad motion_anchor --kernel_type motion --motion_anchor end
bad motion_anchor_lrate --kernel_type motion --motion_anchor_lrate -1
bad motion_refine_pose --kernel_type motion --motion_refine_pose 2
bad shake_patches --kernel_type motion --shake_patches -1
bad "shake_patches needs kernel_type motion" --kernel_type defocus --shake_patches 2
bad shake_patch_size --kernel_type motion --shake_patches 2 --shake_patch_size 1
bad "shake_patch_size 200 is larger" --kernel_type motion --shake_patches 2 --shake_patch_size 200
bad shake_gn_damping --kernel_type motion --shake_patches 2 --shake_gn_damping -1
bad shake_every --kernel_type motion --shake_patches 2 --shake_every 0
bad shake_start_at --kernel_type motion --shake_patches 2 --shake_start_at 1.5
bad shake_edge --kernel_type motion --shake_patches 2 --shake_edge -1
bad shake_edge_shape --kernel_type motion --shake_patches 2 --shake_edge_shape 2
bad shake_edge_end --kernel_type motion --shake_patches 2 --shake_edge_end 0.1
bad motion_pose_prior --kernel_type motion --motion_refine_pose 1 --motion_pose_prior -1
bad "motion_refine_pose needs kernel_type motion" --kernel_type defocus --motion_refine_pose 1
bad jitter_loss --kernel_type motion --jitter_loss double
bad "jitter_loss paired needs motion_samples" --kernel_type motion --motion_jitter --jitter_loss paired --motion_samples 1
bad "jitter_loss paired needs defocus_samples" --kernel_type defocus --jitter_loss paired --defocus_samples 1
bad blur_samples_late --kernel_type motion --blur_samples_late -1
bad blur_samples_late_at --kernel_type defocus --blur_samples_late 9 --blur_samples_late_at 1.5
bad kernel_type --kernel_type shake
bad distortion_loss --distortion_loss -0.01
bad train_early_stop --train_early_stop 2
bad hash_mlp_bf16 --hash_mlp_bf16 2
bad kernel_anchor_weight --kernel_type deformablesparsekernel --kernel_anchor_weight 1
bad "jitter_loss paired needs kernel_type motion with motion_jitter" --kernel_type motion --jitter_loss paired
bad "jitter_loss paired needs kernel_type motion with motion_jitter" --kernel_type deformablesparsekernel --jitter_loss paired
BAD_BACKBONE=$MLP bad "distortion_loss needs backbone = hash" --distortion_loss 0.01
BAD_BACKBONE=$MLP bad "prop_samples needs backbone = hash" --prop_samples 64
bad prop_samples --prop_samples 2
bad prop_fine --prop_samples 64 --prop_fine 1
bad interlevel_loss --prop_samples 64 --interlevel_loss 0
bad render_prop_samples --prop_samples 64 --render_prop_samples 3
bad diff_loss --diff_loss -1
bad "diff_loss needs N_rand >= 2" --diff_loss 1 --N_rand 1
bad "diff_loss cannot be combined with jitter_loss paired" --kernel_type motion --motion_jitter --jitter_loss paired --diff_loss 1
bad render_prop_fine --prop_samples 64 --render_prop_fine 1
bad "render_prop_samples / render_prop_fine need the proposal sampler" --render_prop_fine 16
# motion_init: the control poses a run starts from (tools/blender/true_paths.py writes a scene's
# true paths so). npy_f32 FILE SHAPE BYTE4: a float32 .npy of SHAPE ("a, b, c"), every value the
# little-endian 4 bytes BYTE4 (printf escapes)
npy_f32() {
    local n=1 d h
    for d in ${2//,/ }; do n=$((n * d)); done
    h="{'descr': '<f4', 'fortran_order': False, 'shape': ($2), }"
    while [ $(((10 + ${#h} + 1) % 64)) -ne 0 ]; do h="$h "; done
    { printf '\x93NUMPY\x01\x00'; printf "\\x$(printf %02x $(((${#h} + 1) % 256)))\\x$(printf %02x $(((${#h} + 1) / 256)))";
      printf '%s\n' "$h"; for ((i = 0; i < n; i++)); do printf "$3"; done; } >"$1"
}
NV=$(ls "$SRC/demo/room1_motion/images_2" | wc -l)
npy_f32 "$TMP/zero.npy" "$NV, 4, 6" '\x00\x00\x00\x00'
npy_f32 "$TMP/turn.npy" "$NV, 4, 6" '\x0a\xd7\x23\x3c' # 0.01: about 1 px of the demo's 250 px focal length
npy_f32 "$TMP/short.npy" "$NV, 2, 6" '\x00\x00\x00\x00'
MI="--kernel_type motion --motion_ctrl 4 --N_iters 4"
if run "$TMP/mi-none" mi-none $HASH $MI && run "$TMP/mi-zero" mi-zero $HASH $MI --motion_init "$TMP/zero.npy" &&
    run "$TMP/mi-turn" mi-turn $HASH $MI --motion_init "$TMP/turn.npy"; then
    C=demo_room1_motion/ckpt_000004.bin
    cmp -s "$TMP/mi-none/$C" "$TMP/mi-zero/$C" && ! cmp -s "$TMP/mi-none/$C" "$TMP/mi-turn/$C" &&
        ok "motion_init: zeros give the checkpoint of no motion_init, 0.01 another" ||
        fail "motion_init: zeros should equal the default start and 0.01 differ from it"
fi
bad "motion_init needs a float32 or float64 array of shape ($NV, 4, 6)" --kernel_type motion --motion_ctrl 4 \
    --motion_init "$TMP/short.npy"
bad "cannot open" --kernel_type motion --motion_init "$TMP/none.npy"
bad "motion_init needs kernel_type motion" --kernel_type defocus --motion_init "$TMP/zero.npy"
bad motion_path_prior --kernel_type motion --motion_path_prior -1
bad "motion_path_prior needs kernel_type motion" --kernel_type defocus --motion_path_prior 1e-7
bad motion_gauge --kernel_type motion --motion_gauge middle
bad "motion_gauge centroid needs kernel_type motion" --kernel_type defocus --motion_gauge centroid
bad motion_gauge_prior --kernel_type motion --motion_gauge_prior -1
bad "motion_gauge_prior needs kernel_type motion" --kernel_type defocus --motion_gauge_prior 1e-4
bad "soft form of motion_gauge centroid" --kernel_type motion --motion_gauge centroid --motion_gauge_prior 1e-4
# resuming a defocus run with the other defocus_param: one line that says which to add
for p in lens:linear linear:lens; do
    if run "$TMP/dparam-$p" "dparam-$p" $HASH --kernel_type defocus --defocus_param ${p%:*} --N_iters 4; then
        "$BIN" train --basedir "$TMP/dparam-$p" $HASH --kernel_type defocus --defocus_param ${p#*:} --N_iters 8 \
            $COMMON >"$TMP/dparam.out" 2>"$TMP/dparam.err"
        rc=$?
        if [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/dparam.err")" -eq 1 ] && grep -q -- "add --defocus_param ${p%:*}" "$TMP/dparam.err"; then
            ok "defocus_param ${p%:*} resumed as ${p#*:} -> $(cat "$TMP/dparam.err")"
        else
            fail "defocus_param ${p%:*} resumed as ${p#*:}: status $rc, stderr: $(cat "$TMP/dparam.err")"
        fi
    fi
done
cli_finish
