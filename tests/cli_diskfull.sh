# Unwritable output: a clear one-line error, a non-zero exit status, and the
# last good checkpoint intact. Cases: a basedir that cannot be created; a run
# folder that is a file; a
# checkpoint write that fails with ENOSPC (its .tmp name planted as a link to
# /dev/full); a checkpoint that cannot be renamed into place (a directory in
# the way); a really full filesystem (a small tmpfs, when mount is permitted);
# a read-only folder (chmod, when not running as root); the memory check.
# usage: bash cli_diskfull.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_diskfull.XXXXXX")
MNT=
trap '[ -n "$MNT" ] && umount "$MNT" 2>/dev/null; chmod -R u+w "$TMP" 2>/dev/null; rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

tiny_mlp 10

# --- a basedir that cannot be created (its parent is a file) -----------------
echo x >"$TMP/file"
"$BIN" train $(args "$TMP/file/logs") --N_iters 2 >/dev/null 2>"$TMP/mk.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/mk.err" && grep -q "$TMP/file" "$TMP/mk.err" &&
    ok "basedir under a file: exit 2: $(cat "$TMP/mk.err")" || fail "basedir under a file: status $rc: $(cat "$TMP/mk.err")"

# --- the run's own folder is a file: refused as such, before any write -------
mkdir -p "$TMP/asfile" && echo x >"$TMP/asfile/$E"
"$BIN" train $(args "$TMP/asfile") --N_iters 2 >/dev/null 2>"$TMP/af.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/af.err" && grep -q "$TMP/asfile/$E: exists and is not a directory" "$TMP/af.err" &&
    [ "$(cat "$TMP/asfile/$E")" = x ] && ok "the run's folder is a file: exit 2: $(cat "$TMP/af.err")" ||
    fail "the run's folder is a file: status $rc: $(cat "$TMP/af.err")"

# a good checkpoint at 10 to protect
"$BIN" train $(args "$TMP/run") --N_iters 10 >/dev/null 2>"$TMP/run.err" || { fail "first run: $(cat "$TMP/run.err")"; exit 1; }
D=$TMP/run/$E
cp "$D/ckpt_000010.bin" "$TMP/good10.bin"

# --- disk full while writing ckpt_000020 (ENOSPC from /dev/full) -------------
if [ -w /dev/full ]; then
    ln -s /dev/full "$D/ckpt_000020.bin.tmp"
    "$BIN" train $(args "$TMP/run") --N_iters 30 >"$TMP/full.out" 2>"$TMP/full.err"
    rc=$?
    [ $rc -ne 0 ] || fail "disk full: exit status 0"
    cli_one_line "$TMP/full.err" && grep -q 'No space left on device.*the last good checkpoint is .*ckpt_000010.bin' "$TMP/full.err" ||
        fail "disk full: expected one line with the error and the last good checkpoint: $(cat "$TMP/full.err")"
    cmp -s "$TMP/good10.bin" "$D/ckpt_000010.bin" || fail "disk full: ckpt_000010.bin changed"
    ls "$D" | grep -Eq 'ckpt_000020|\.tmp$' && fail "disk full: left $(ls "$D" | grep -E 'ckpt_000020|\.tmp$')"
    [ $FAILS -eq 0 ] && ok "disk full: exit $rc: $(cat "$TMP/full.err")"
    rm -f "$D/ckpt_000020.bin.tmp"
else
    echo "skip disk full through /dev/full: not writable here"
fi

# --- the checkpoint cannot be renamed into place -----------------------------
mkdir -p "$D/ckpt_000020.bin/x"
"$BIN" train $(args "$TMP/run") --N_iters 30 >"$TMP/ren.out" 2>"$TMP/ren.err"
rc=$?
[ $rc -ne 0 ] && cli_one_line "$TMP/ren.err" && grep -q 'cannot rename into place.*last good checkpoint is .*ckpt_000010.bin' "$TMP/ren.err" ||
    fail "rename blocked: status $rc: $(cat "$TMP/ren.err")"
cmp -s "$TMP/good10.bin" "$D/ckpt_000010.bin" || fail "rename blocked: ckpt_000010.bin changed"
ls "$D" | grep -q '\.tmp$' && fail "rename blocked: .tmp left"
[ $FAILS -eq 0 ] && ok "rename blocked: exit $rc: $(cat "$TMP/ren.err")"
rm -rf "$D/ckpt_000020.bin"
# and the run resumes from ckpt_000010.bin once the way is clear
"$BIN" train $(args "$TMP/run") --N_iters 20 >"$TMP/ok.out" 2>"$TMP/ok.err" &&
    grep -q 'Resuming from .*ckpt_000010.bin' "$TMP/ok.out" || fail "resume after the failures: $(cat "$TMP/ok.err")"

# --- a really full filesystem: a small tmpfs that fills up during the run ------
mkdir -p "$TMP/mnt"
sz=$(stat -c %s "$TMP/good10.bin")
if mount -t tmpfs -o size=$(((sz * 3 / 2 + 65535) / 1024))k tmpfs "$TMP/mnt" 2>/dev/null; then
    MNT=$TMP/mnt
    "$BIN" train $(args "$MNT") --N_iters 60 >"$TMP/tf.out" 2>"$TMP/tf.err"
    rc=$?
    good=$(grep -o 'last good checkpoint is [^ ]*ckpt_[0-9]*\.bin' "$TMP/tf.err" | awk '{print $NF}')
    [ $rc -ne 0 ] && cli_one_line "$TMP/tf.err" && grep -q 'No space left on device' "$TMP/tf.err" && [ -n "$good" ] ||
        fail "tmpfs full: status $rc: $(cat "$TMP/tf.err")"
    if [ -n "$good" ]; then
        # the named checkpoint is exactly what an unhindered run has at that step
        n=$(basename "$good" .bin | sed 's/^ckpt_0*//')
        "$BIN" train $(args "$TMP/tfref") --N_iters "$n" >/dev/null 2>&1
        cmp -s "$TMP/tfref/$E/$(basename "$good")" "$good" || fail "tmpfs full: $good is not intact"
    fi
    [ $FAILS -eq 0 ] && ok "tmpfs full: exit $rc: $(cat "$TMP/tf.err")"
    umount "$MNT" && MNT=
else
    echo "skip tmpfs full: mount not permitted here"
fi

# --- a read-only output folder (root ignores permissions) ---------------------
if [ "$(id -u)" -ne 0 ]; then
    chmod a-w "$D"
    "$BIN" train $(args "$TMP/run") --N_iters 30 >/dev/null 2>"$TMP/ro.err"
    rc=$?
    chmod u+w "$D"
    [ $rc -eq 2 ] && cli_one_line "$TMP/ro.err" && grep -q "cannot write" "$TMP/ro.err" &&
        ok "read-only folder: exit 2: $(cat "$TMP/ro.err")" || fail "read-only folder: status $rc: $(cat "$TMP/ro.err")"
else
    echo "skip read-only folder: running as root"
fi

# --- memory: an absurd N_rand is refused before anything is allocated --------
"$BIN" train $(args "$TMP/mem") --N_rand 16000000 --N_iters 2 >"$TMP/mem.out" 2>"$TMP/mem.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/mem.err" && grep -q 'needs about [0-9.]* GiB.*GiB available; lower N_rand' "$TMP/mem.err" ||
    fail "absurd N_rand: status $rc: $(cat "$TMP/mem.err")"
[ -e "$TMP/mem/$E/config.txt" ] && fail "absurd N_rand: config.txt written for a run that was refused"
[ -e "$TMP/mem" ] && fail "absurd N_rand: the refused run left its folders: $(find "$TMP/mem" | head -3)"
[ $FAILS -eq 0 ] && ok "absurd N_rand: exit 2: $(cat "$TMP/mem.err")"
# the estimate is in the start line; a limit below it refuses a normal run
grep -q 'memory about [0-9.]* GiB' "$TMP/ok.out" || fail "no memory estimate in the start line"
DN_MEM_AVAILABLE_MIB=1 "$BIN" train $(args "$TMP/mem") --N_iters 2 >/dev/null 2>"$TMP/mem1.err"
rc=$?
[ $rc -eq 2 ] && grep -q '0.0 GiB available' "$TMP/mem1.err" || fail "1 MiB available: status $rc: $(cat "$TMP/mem1.err")"

cli_finish
