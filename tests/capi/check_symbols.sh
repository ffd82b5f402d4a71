#!/usr/bin/env bash
# libvtvl.so exports the C API and nothing else (ctest capi_exported_symbols):
# every dynamic symbol it defines is vtvl_*, apart from the linker's own
# markers listed here; and every function declared in vtvl.h is exported.
# usage: check_symbols.sh <libvtvl.so>
set -euo pipefail
lib=$1
header=$(dirname "$0")/../../core/include/vtvl/vtvl.h
syms=$(nm -D --defined-only "$lib" | awk '{print $3}' | sed 's/@.*//')
linker_markers='^(_init|_fini|_edata|_end|__bss_start)$'
others=$(grep -vE '^vtvl_' <<<"$syms" | grep -vE "$linker_markers" || true)
if [ -n "$others" ]; then
  echo "libvtvl.so exports symbols outside the C API:"
  head -20 <<<"$others"
  exit 1
fi
declared=$(grep -oE 'VTVL_API [^(]*\(' "$header" | grep -oE 'vtvl_[a-z0-9_]+\($' | tr -d '(' | sort -u)
missing=$(comm -23 <(echo "$declared") <(grep -E '^vtvl_' <<<"$syms" | sort -u))
if [ -n "$missing" ]; then
  echo "declared in vtvl.h but not exported: $missing"
  exit 1
fi
echo "libvtvl.so: $(grep -cE '^vtvl_' <<<"$syms") vtvl_* symbols, no others (linker markers aside)"
