#!/usr/bin/env bash
# The C API as a flight team links it (ctest capi_c99_program_vs_cpp):
#   1. install the build tree to a temporary prefix (cmake --install);
#   2. compile test_capi.c as C99 (-std=c99 -pedantic-errors) with the flags
#      pkg-config gives for the installed vtvl.pc, and the ten-line example
#      of docs/c_api.md with docs_example_main.c the same way;
#   3. run the C++ loop (vtvl_capi_reference) and the C program on the paper's
#      files: the C program checks every command against the C++ ones bit for bit;
#   4. run the docs example, built once more by CMake through find_package(vtvl)
#      (the installed vtvlConfig.cmake and its imported target vtvl::vtvl).
# usage: run_c_test.sh <build dir> <source dir> <vtvl_capi_reference> <C compiler>
set -euo pipefail
build=$1 src=$2 reference=$3 cc=$4
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
files=$src/jobs/paper

cmake --build "$build" --target vtvl_shared >/dev/null
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
libdir=$(realpath "$(dirname "$(find "$tmp/prefix" -name vtvl.pc)")/..")
export PKG_CONFIG_PATH=$libdir/pkgconfig
test "$(pkg-config --modversion vtvl)" != ""
flags=(-std=c99 -pedantic-errors -Wall -Wextra -Werror -O2 -ffp-contract=off)
# shellcheck disable=SC2046
"$cc" "${flags[@]}" "$src/tests/capi/test_capi.c" -o "$tmp/test_capi" $(pkg-config --cflags --libs vtvl)

# The docs' example: the C block after the marker in docs/c_api.md.
awk '/<!-- compiled by tests\/capi\/run_c_test.sh -->/{m=1; next} m && /^```c/{f=1; next} f && /^```/{exit} f' \
  "$src/docs/c_api.md" > "$tmp/example.c"
test -s "$tmp/example.c" || { echo "no example found in docs/c_api.md"; exit 1; }
echo "docs/c_api.md example: $(wc -l < "$tmp/example.c") lines"
# shellcheck disable=SC2046
"$cc" "${flags[@]}" -include "$tmp/example.c" "$src/tests/capi/docs_example_main.c" -o "$tmp/example" \
  $(pkg-config --cflags --libs vtvl)

"$reference" "$files" "$tmp/reference.txt"
export LD_LIBRARY_PATH=$libdir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
# The program runs on the installed library, not the build tree's.
loaded=$(ldd "$tmp/test_capi")
grep -q "$libdir/libvtvl" <<<"$loaded" || { echo "test_capi does not load the installed libvtvl:"; echo "$loaded"; exit 1; }
"$tmp/test_capi" "$files" "$tmp/reference.txt"
"$tmp/example" "$files"

mkdir -p "$tmp/cmake_user"
cat > "$tmp/cmake_user/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.20)
project(vtvl_user C)
find_package(vtvl 0.1 CONFIG REQUIRED)
add_executable(example $src/tests/capi/docs_example_main.c)
target_compile_options(example PRIVATE -include $tmp/example.c)
target_link_libraries(example PRIVATE vtvl::vtvl)
CMAKE
cmake -S "$tmp/cmake_user" -B "$tmp/cmake_user/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_C_COMPILER="$cc" >/dev/null
cmake --build "$tmp/cmake_user/build" >/dev/null
"$tmp/cmake_user/build/example" "$files"
