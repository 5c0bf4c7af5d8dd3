#!/usr/bin/env bash
# Include layering of the C++ engine (docs/ARCHITECTURE.md): bindings -> sim -> linalg/model ->
# partition/collision/mesh -> common.  A lower layer that includes a higher one, or pybind11 outside
# the bindings, fails here with the offending lines.
set -uo pipefail
cd "$(dirname "$0")/.."
src=cpp/muslin
status=0

violations() {  # $1: message, $2: the offending grep lines
    local hits=$2
    if [ -n "$hits" ]; then
        echo "layer check: $1" >&2
        echo "$hits" >&2
        status=1
    fi
}

# Nothing below the simulator includes it.
violations "these files below sim/ include muslin/sim/ (move the shared type down a layer):" \
    "$(grep -rnE '#include[[:space:]]*[<"]muslin/sim/' \
        "$src/collision" "$src/model" "$src/linalg" "$src/partition" "$src/mesh" "$src/common" 2>/dev/null)"

# common/ is the bottom layer: it includes no other engine folder.
violations "these files in common/ include a higher layer (common/ may only include common/):" \
    "$(grep -rnE '#include[[:space:]]*[<"]muslin/' "$src/common" 2>/dev/null | grep -vE 'muslin/common/')"

# pybind11 belongs to the bindings alone.
violations "these files outside cpp/bindings/ include pybind11 (keep the engine free of Python):" \
    "$(grep -rnE '#include[[:space:]]*[<"]pybind11' cpp --include='*.hpp' --include='*.cpp' --include='*.h' 2>/dev/null |
        grep -v '^cpp/bindings/')"

[ "$status" -eq 0 ] && echo "layer check: ok"
exit "$status"
