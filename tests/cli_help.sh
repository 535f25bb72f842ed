# --help / -h / help: usage on stdout, exit status 0, for the program and for
# every command that src/cli/main.c dispatches (read from it, so a new command
# cannot go untested); help never reads a config or touches a scene.
# usage: bash cli_help.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_help.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
. "$SRC/tests/lib/cli_common.sh"

CMDS=$(grep -o 'if (!strcmp(cmd, "[a-z]*")) return cmd_' "$SRC/src/cli/main.c" | sed 's/.*"\([a-z]*\)".*/\1/')
[ "$(echo $CMDS | wc -w)" -ge 6 ] || fail "found only '$CMDS' dispatched in src/cli/main.c"

# expect_help NAME REGEX ARGS...: exit 0, REGEX on stdout, nothing on stderr, no file made
expect_help() {
    local name=$1 re=$2
    shift 2
    (cd "$TMP/cwd" && timeout 30 "$BIN" "$@" >"$TMP/out" 2>"$TMP/err")
    local rc=$?
    if [ $rc -ne 0 ]; then fail "$name: exit status $rc, expected 0: $(head -c 300 "$TMP/err")"; return; fi
    if [ -s "$TMP/err" ]; then fail "$name: wrote to stderr: $(head -c 300 "$TMP/err")"; return; fi
    if ! grep -Eq -- "$re" "$TMP/out"; then fail "$name: stdout does not match /$re/: $(head -c 300 "$TMP/out")"; return; fi
    if [ -n "$(ls -A "$TMP/cwd")" ]; then fail "$name: created $(ls -A "$TMP/cwd")"; rm -rf "$TMP/cwd"/*; return; fi
    ok "$name: exit 0, $(wc -l <"$TMP/out") lines of usage"
}
mkdir -p "$TMP/cwd"

for c in $CMDS; do
    re="^  deblur-nerf $c "
    expect_help "$c --help" "$re" "$c" --help
    expect_help "$c -h" "$re" "$c" -h
    expect_help "help $c" "$re" help "$c"
    # after other arguments, even ones that would be errors (a missing config, a stray word)
    expect_help "$c ... --help" "$re" "$c" --config "$TMP/no_such.txt" stray --help
    # the command's own options are listed (only for commands that take --options)
    case $c in
    train) expect_help "train --help lists --time_budget" "--time_budget" train --help ;;
    render) expect_help "render --help lists --kernels" "--kernels VIEW" render --help ;;
    colmap) expect_help "colmap --help lists --compare-poses" "--compare-poses" colmap --help ;;
    esac
done

# the program's usage names every command
for a in --help -h help; do
    expect_help "deblur-nerf $a" "^usage: deblur-nerf <command>" "$a"
    for c in $CMDS; do
        grep -q "^  $c " "$TMP/out" || fail "deblur-nerf $a: usage does not list $c"
    done
done

# no command: the usage on stderr, exit 2; help of an unknown command: one line, exit 2
"$BIN" >"$TMP/out" 2>"$TMP/err"
rc=$?
[ $rc -eq 2 ] && [ ! -s "$TMP/out" ] && grep -q '^usage: deblur-nerf' "$TMP/err" &&
    ok "no command: exit 2, usage on stderr" || fail "no command: exit $rc"
"$BIN" help frobnicate >"$TMP/out" 2>"$TMP/err"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/err")" -eq 1 ] && grep -q frobnicate "$TMP/err" &&
    ok "help frobnicate: exit 2, $(cat "$TMP/err")" || fail "help frobnicate: exit $rc: $(cat "$TMP/err")"

cli_finish
