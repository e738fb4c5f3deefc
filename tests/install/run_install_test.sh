#!/usr/bin/env bash
# Installs the build tree into a temporary prefix and builds out-of-tree consumers against it,
# the way an embedder would: through find_package(occwm CONFIG) and through pkg-config.
#   run_install_test.sh BUILD_DIR SOURCE_DIR MODEL.occwm SEQUENCE.occseq WORK_DIR
# Checks: the package files and the soname are there, the installed headers are exactly the
# embedding API, the static library carries no reference kernel, no installed header but geometry_eigen.h
# includes Eigen, every installed header compiles on its own (the C ones also as C99), every
# consumer builds with only the prefix on its paths and forecasts.
set -euo pipefail
build=$1 src=$2 model=$3 seq=$4 work=$5
rm -rf "$work"
mkdir -p "$work"
prefix="$work/prefix"

fail() { echo "install test: $*" >&2; exit 1; }

echo "== cmake --install into $prefix" >&2
cmake --install "$build" --prefix "$prefix" > "$work/install.log"

libdir=$(cd "$prefix" && ls -d lib*/ | head -n 1)
libdir=${libdir%/}
for f in include/occwm/occwm.h include/occwm/session.h "$libdir/cmake/occwm/occwmConfig.cmake" \
  "$libdir/cmake/occwm/occwmConfigVersion.cmake" "$libdir/pkgconfig/occwm.pc" \
  "$libdir/liboccwm.a" bin/occwm share/occwm/schema/occwm.fbs share/occwm/schema/occseq.fbs; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done
soname=$(objdump -p "$prefix/$libdir/liboccwm.so" | awk '/SONAME/ {print $2}')
[[ "$soname" =~ ^liboccwm\.so\.[0-9]+\.[0-9]+$ ]] || fail "unexpected soname '$soname'"
[ -e "$prefix/$libdir/$soname" ] || fail "$soname is not installed"
# The kernels' reference twins are test code (occwm_kernel_reference): not in the shipped library.
ref_symbols=$(nm -C --defined-only "$prefix/$libdir/liboccwm.a" 2>/dev/null | grep -c 'kernels::ref::' || true)
[ "$ref_symbols" = "0" ] || fail "liboccwm.a carries $ref_symbols reference-kernel symbols"
eigen_headers=$(grep -l "Eigen/" "$prefix"/include/occwm/*.h | grep -v geometry_eigen.h || true)
[ -z "$eigen_headers" ] || fail "installed headers include Eigen: $eigen_headers"
cli_version=$("$prefix/bin/occwm" --version) || fail "the installed CLI does not run"

echo "== the installed headers are the embedding API, nothing more" >&2
# (The block IR, the model-file loader and the tools' file / metric helpers live in
# runtime/internal, in-tree only.)
embedding_api="classes.h error.h geometry.h geometry_eigen.h grid.h limits.h load_options.h model.h
model_info.h occwm.h occwm_sequence.h runtime_log.h sequence.h session.h session_params.h
snapshot.h status.h trace.h"
installed=$(cd "$prefix/include" && find . -type f | sed 's|^\./||' | sort | tr '\n' ' ')
wanted=$(for h in $embedding_api; do echo "occwm/$h"; done | sort | tr '\n' ' ')
[ "$installed" = "$wanted" ] || fail "installed headers differ from the embedding API:
  installed: $installed
  expected:  $wanted"

echo "== every installed header compiles on its own (C++20; the C API's also as C99)" >&2
for h in "$prefix"/include/occwm/*.h; do
  name=$(basename "$h")
  extra=()
  [ "$name" = geometry_eigen.h ] && extra=(-I/usr/include/eigen3)
  printf '#include "occwm/%s"\n' "$name" > "$work/one_header.cpp"
  c++ -std=c++20 -fsyntax-only -Wall -Wextra -Werror -I"$prefix/include" "${extra[@]}" \
    "$work/one_header.cpp" || fail "$name does not compile on its own (C++20)"
done
for name in occwm.h occwm_sequence.h; do
  printf '#include "occwm/%s"\n' "$name" > "$work/one_header.c"
  cc -std=c99 -pedantic -fsyntax-only -Wall -Wextra -Werror -I"$prefix/include" \
    "$work/one_header.c" || fail "$name does not compile on its own (C99)"
done

echo "== find_package consumer" >&2
cmake -S "$src/tests/install/consumer" -B "$work/consumer" -G Ninja \
  -DCMAKE_PREFIX_PATH="$prefix" -DOCCWM_EXAMPLE_C="$src/examples/embed_c/main.c" \
  > "$work/consumer-configure.log" || { cat "$work/consumer-configure.log" >&2; fail "configure"; }
cmake --build "$work/consumer" > "$work/consumer-build.log" ||
  { cat "$work/consumer-build.log" >&2; fail "build"; }
"$work/consumer/consumer_c" "$model" "$seq" 1000 1
"$work/consumer/consumer_cpp" "$model" "$seq"
"$work/consumer/consumer_cpp_static" "$model" "$seq"

echo "== pkg-config consumer" >&2
export PKG_CONFIG_PATH="$prefix/$libdir/pkgconfig"
version=$(pkg-config --modversion occwm)
[ -n "$version" ] || fail "pkg-config finds no occwm"
[ "$cli_version" = "occwm $version" ] || fail "CLI says '$cli_version', pkg-config '$version'"
[[ "$soname" == "liboccwm.so.${version%.*}" ]] || fail "soname $soname for version $version"
cflags=$(pkg-config --cflags occwm)
libs=$(pkg-config --libs occwm)
rpath="-Wl,-rpath,$prefix/$libdir"
# shellcheck disable=SC2086 # the flags are word lists
cc -std=c11 -Wall -Wextra -Werror $cflags "$src/examples/embed_c/main.c" -o "$work/pc_c" $libs "$rpath"
# shellcheck disable=SC2086
c++ -std=c++20 -Wall -Wextra -Werror $cflags "$src/tests/install/consumer/consumer.cpp" \
  -o "$work/pc_cpp" $libs "$rpath"
"$work/pc_c" "$model" "$seq" 1000 1
"$work/pc_cpp" "$model" "$seq"
echo "install test: occwm $version installed, find_package and pkg-config consumers ran" >&2
