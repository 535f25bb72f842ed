#!/usr/bin/env bash
# Builds the libFuzzer targets in fuzz/ with clang (fuzzer + ASan + UBSan) and
# runs each for a bounded time.
#   scripts/fuzz.sh [SECONDS] [TARGET...]    (default 30 s, all targets)
# Env: FUZZ_BUILD (default build-fuzz), CLANG (default clang), FUZZ_JOBS.
# Prints per target: executions, exec/s, crashes (with the artifact path).
# New corpus entries go to $FUZZ_BUILD/corpus/<target>; fuzz/corpus/<target>
# (the committed seeds) is only read. Exit status 1 if any target crashed.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-30}
shift || true
out=${FUZZ_BUILD:-build-fuzz}
cc=${CLANG:-clang}
command -v "$cc" >/dev/null || { echo "fuzz.sh: $cc not found (needs clang with libFuzzer)"; exit 77; }
mkdir -p "$out"

stbinc=$(for d in /usr/include/stb /usr/local/include/stb /usr/include; do [ -f $d/stb_image.h ] && echo $d && break; done)
cflags="-std=c11 -g -O1 -D_POSIX_C_SOURCE=200809L -fsanitize=fuzzer,address,undefined
        -fno-sanitize-recover=undefined -fno-omit-frame-pointer -Wall -Wno-unused-parameter -I$stbinc"
# The numeric sources (checkpoint, params, adam) as the program builds them: float.
ckpt_src="src/train/checkpoint.c src/train/adam.c src/core/params.c src/core/err.c src/io/read_file.c"
declare -A src=(
  [npy]="fuzz/fuzz_npy.c src/io/npy.c src/io/read_file.c src/core/err.c"
  [config]="fuzz/fuzz_config.c src/io/config.c src/io/read_file.c src/core/err.c"
  [image]="fuzz/fuzz_image.c fuzz/stb_impl.c src/io/image.c src/io/read_file.c src/core/err.c"
  [checkpoint]="fuzz/fuzz_checkpoint.c $ckpt_src"
)
# Parsers that other work adds: fuzzed once their headers exist.
[ -f src/io/colmap_model.h ] && src[colmap]="fuzz/fuzz_colmap.c src/io/colmap_model.c src/data/colmap_to_llff.c src/io/read_file.c src/core/err.c src/core/cmp.c"
[ -f src/data/blender.h ] && src[blender]="fuzz/fuzz_blender.c src/data/blender.c src/data/llff.c src/data/scene_folder.c src/io/image.c src/io/read_file.c
  src/io/npy.c src/core/err.c src/core/cmp.c fuzz/stb_impl.c"
cjinc=$(for d in /usr/include/cjson /usr/local/include/cjson; do [ -f $d/cJSON.h ] && echo $d && break; done)
declare -A libs=([blender]="-lcjson -lm" [image]="-lm" [config]="-lm" [checkpoint]="-lm" [colmap]="-lm")
# Per-source flags; objects are cached in $out/obj (the 2 shared cores make
# recompiling stb for every run expensive).
defs_of() {
  case $1 in
    src/train/*|src/core/params.c) echo "-DDN_REAL=float" ;;
    src/io/image.c) echo "-DDN_IMAGE_MAX_PIXELS=1048576" ;;  # keeps decode bombs out of the time budget
    # stb 2.27 computes NULL + 0 and memcpy(NULL, p, 0) for an empty first IDAT chunk
    # (stb_image.h:5130 and 1663, found by fuzz_image): undefined in C, harmless in practice
    # (the program links Debian's uninstrumented libstb); those two checks are off for stb's
    # code only. Its JPEG decoder also multiplies a DC sum that a crafted file lets grow
    # without bound by a 16-bit quantiser in int (stb_image.h:2197, found by fuzz_image;
    # checked upstream since 2.28): signed overflow, in practice a wrapped value stored
    # into a short, garbage pixels of a corrupt file; no index or size comes from it.
    # A corrupt progressive JPEG drives its bit count negative (stbi__jpeg_decode_block_prog_ac
    # subtracts code lengths unchecked) and stbi__grow_buffer_unsafe then shifts a byte by
    # 24 - code_bits, 32 or more (stb_image.h:2065, found by fuzz_image in CI): undefined, on
    # x86 a shift by the count mod 32, garbage bits of a corrupt file again; ASan still checks
    # every access that follows.
    fuzz/stb_impl.c) echo "-Wno-sign-compare -fno-sanitize=pointer-overflow,nonnull-attribute,signed-integer-overflow,shift-exponent" ;;
    src/data/*|fuzz/fuzz_blender.c) echo "-I$cjinc" ;;
  esac
}
mkdir -p "$out/obj"
compile() { # source -> prints the object path
  # the flags are part of the name: changing them rebuilds
  local s=$1 o="$out/obj/$(echo "$1" | tr / _).$(echo "$cflags $(defs_of "$1")" | cksum | cut -d' ' -f1).o"
  local stale=1 d
  if [ -f "$o" ] && [ -f "$o.d" ]; then
    stale=0
    for d in $(sed -e 's/\\$//' -e 's/^[^:]*://' "$o.d"); do [ "$d" -nt "$o" ] && stale=1 && break; done
  fi
  if [ $stale = 1 ]; then
    "$cc" $cflags $(defs_of "$s") -MMD -MF "$o.d" -c "$s" -o "$o" >> "$out/build.log" 2>&1 || { cat "$out/build.log"; echo "fuzz.sh: compiling $s failed" >&2; return 1; }
  fi
  echo "$o"
}

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(npy config image checkpoint)
  for t in colmap blender; do [ -z "${src[$t]:-}" ] || targets+=("$t"); done
fi

# Keys of the config parser as a dictionary (the key table in config.c).
grep -o '^ *{"[A-Za-z0-9_]*", K_' src/io/config.c | sed 's/^ *{\("[^"]*"\).*/\1/' > "$out/config.dict"
cat >> "$out/config.dict" <<'DICT'
" = "
": "
"True"
"False"
" # "
"\x0a"
DICT

# Checkpoint seeds of the fuzzer's layout, both element sizes (regenerated: cheap).
for r in float double; do
  def="-DDN_REAL=$r"; [ $r = double ] && def="$def -DDN_REAL_IS_DOUBLE=1"
  seedbin="$out/make_ckpt_seed_$r"
  [ -f "$seedbin" ] && [ -z "$(find fuzz/make_ckpt_seed.c fuzz/ckpt_layout.h $ckpt_src src/train/*.h src/core/*.h -newer "$seedbin")" ] ||
    "$cc" -std=c11 -O1 -D_POSIX_C_SOURCE=200809L $def fuzz/make_ckpt_seed.c $ckpt_src -lm -o "$seedbin"
done

status=0
printf '%-11s %8s %12s %9s %s\n' target seconds executions exec/s crashes
for t in "${targets[@]}"; do
  [ -n "${src[$t]:-}" ] || { echo "fuzz.sh: unknown target $t"; exit 2; }
  bin="$out/fuzz_$t"
  objs=; for f in ${src[$t]}; do objs="$objs $(compile "$f")" || exit 1; done
  "$cc" $cflags $objs ${libs[$t]:-} -o "$bin" >> "$out/build.log" 2>&1 || { cat "$out/build.log"; echo "fuzz.sh: linking $t failed"; exit 1; }
  corpus="$out/corpus/$t"; art="$out/crashes/$t/"
  mkdir -p "$corpus" "$art"; rm -f "$art"*   # count this run's crashes only
  seeds=fuzz/corpus/$t; [ -d "$seeds" ] || seeds=
  if [ $t = checkpoint ]; then
    "$out/make_ckpt_seed_float" "$corpus/seed_f32.bin"; "$out/make_ckpt_seed_double" "$corpus/seed_f64.bin"
  fi
  dict=; [ -f fuzz/$t.dict ] && dict="-dict=fuzz/$t.dict"; [ $t = config ] && dict="-dict=$out/config.dict"
  log="$out/fuzz_$t.log"
  # allocator_may_return_null: a huge allocation must fail cleanly, not abort the process.
  ASAN_OPTIONS=${ASAN_OPTIONS:-allocator_may_return_null=1:detect_leaks=1} \
  UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1} \
  nice -n 19 "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      -artifact_prefix="$art" $dict ${FUZZ_JOBS:+-jobs=$FUZZ_JOBS} "$corpus" $seeds > "$log" 2>&1 || true
  execs=$({ grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" || true; } | awk '{s+=$2} END{print s+0}')
  # after a crash there are no final stats: the last status line has the count
  [ "$execs" != 0 ] || execs=$({ grep -ao '^#[0-9]*' "$log" || true; } | tail -1 | tr -d '#')
  rate=$({ grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" || true; } | awk '{s+=$2} END{print s+0}')
  ncrash=$(find "$art" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l)
  what=$ncrash; [ "$ncrash" -gt 0 ] && { what="$ncrash ($(ls -t "$art" | head -1); log $log)"; status=1; }
  printf '%-11s %8s %12s %9s %s\n' "$t" "$secs" "$execs" "$rate" "$what"
done
exit $status
