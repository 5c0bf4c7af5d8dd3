#!/usr/bin/env bash
# The scripting layer never imports bpy: only the Blender side, addon/muslin/blender/, may.
# Everything else in the muslin package must import (and be tested) without Blender's module.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGE=addon/muslin
if [[ ! -d "$PACKAGE/blender" ]]; then
    echo "check_no_bpy: $PACKAGE/blender not found; run from a Muslin checkout" >&2
    exit 2
fi
# `import bpy`, `import bpy.types`, `from bpy import ...`, `from bpy.props import ...`, also
# indented (a function-level import counts too), also `import os, bpy`.
PATTERN='^[[:space:]]*(import[[:space:]].*\bbpy\b|from[[:space:]]+bpy(\.|[[:space:]]))'
if hits=$(grep -rnE --include='*.py' "$PATTERN" "$PACKAGE" --exclude-dir=blender --exclude-dir=__pycache__); then
    echo "check_no_bpy: bpy imported outside $PACKAGE/blender/:" >&2
    echo "$hits" >&2
    echo "check_no_bpy: move that code into muslin.blender (imported lazily by its caller), or pass the" >&2
    echo "              Blender data in as plain arrays (see muslin.blender_mapping)." >&2
    exit 1
fi
echo "check_no_bpy: no bpy import outside $PACKAGE/blender/"
