"""Package the Muslin Blender extension as an installable .zip, with the engine as a bundled wheel.

    python tools/build_extension.py                      # build the muslin wheel from this checkout
    python tools/build_extension.py --wheel dist/muslin-0.1.0-cp311-cp311-manylinux_2_34_x86_64.whl
    python tools/build_extension.py --no-wheels          # add-on only: muslin already in Blender's Python

What it does:
1. copies the add-on, addon/muslin/blender (without the modules that serve only the wheel's
   command line, NOT_IN_EXTENSION), to a staging folder;
2. puts the wheels in its ./wheels/:
   - the muslin wheel: ``--wheel``, or built with ``pip wheel`` into the output folder (kept for
     reuse). A local build is tagged ``linux_x86_64`` and runs on machines like this one; for a
     portable one run ``auditwheel repair`` on it and pass the result with ``--wheel ... --no-deps``;
   - the engine's compiled runtime dependencies, cmeel-metis and cmeel-gklib (the shared METIS
     libraries the module finds through its RPATH), fetched with ``pip download`` unless
     ``--no-deps`` (an auditwheel-repaired wheel bundles them);
   - not numpy: Blender ships it;
3. lists them, and the platforms they run on, in the staged blender_manifest.toml;
4. builds ``<output-dir>/muslin-<version>.zip`` with Blender's own extension builder, which
   validates the manifest: ``blender --command extension build`` (``--blender PATH``, or
   ``blender`` on PATH), else the same tool shipped inside the ``bpy`` module.

Install: Blender > Edit > Preferences > Get Extensions > Install from Disk, or
``blender --command extension install-file -r user_default -e dist/muslin-0.1.0.zip``.

Blender 4.2 to 5.0 run Python 3.11: the muslin wheel must be built by a Python 3.11 (cp311).
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON_DIR = os.path.join(REPO_ROOT, "addon", "muslin", "blender")
# The Blender side of `muslin bake` and `muslin bench blender`: used from the muslin wheel, not in Blender.
NOT_IN_EXTENSION = ("cli.py", "bench.py")
RUNTIME_DEPENDENCIES = ("cmeel-metis", "cmeel-gklib")
BLENDER_PYTHON = (3, 11)

_WHEEL_NAME = re.compile(r"^(?P<name>[^-]+)-(?P<version>[^-]+)(-\d[^-]*)?-(?P<py>[^-]+)-(?P<abi>[^-]+)-(?P<plat>[^-]+)\.whl$")


def blender_platforms(wheel_filename: str) -> set[str]:
    """Blender platform names ("linux-x64", ...) a wheel runs on; empty for a pure ("any") wheel."""
    match = _WHEEL_NAME.match(os.path.basename(wheel_filename))
    if match is None:
        raise ValueError(f"{wheel_filename}: not a wheel file name (name-version-python-abi-platform.whl)")
    platforms = set()
    for tag in match["plat"].split("."):
        if tag == "any":
            continue
        arch = "arm64" if ("arm64" in tag or "aarch64" in tag) else "x64"
        if tag.startswith(("manylinux", "musllinux", "linux")):
            platforms.add(f"linux-{arch}")
        elif tag.startswith("macosx"):
            platforms.update({"macos-arm64", "macos-x64"} if "universal" in tag else {f"macos-{arch}"})
        elif tag.startswith("win"):
            platforms.add(f"windows-{arch}")
        else:
            raise ValueError(f"{wheel_filename}: unknown wheel platform tag {tag!r}")
    return platforms


def staged_manifest(manifest_text: str, wheel_names: list[str]) -> str:
    """The manifest with ``wheels`` (and ``platforms`` when the wheels are platform-specific) set.

    Top-level keys must precede the first ``[table]`` in TOML, so they go just before it.
    """
    lines = [line for line in manifest_text.splitlines() if not re.match(r"^\s*(wheels|platforms)\s*=", line)]
    extra = []
    if wheel_names:
        extra.append("wheels = [" + ", ".join(f'"./wheels/{w}"' for w in wheel_names) + "]")
        platform_sets = [blender_platforms(w) for w in wheel_names]
        specific = [p for p in platform_sets if p]
        if specific:
            common = set.intersection(*specific)
            if not common:
                raise ValueError(f"the wheels share no platform: {wheel_names}")
            extra.append("platforms = [" + ", ".join(f'"{p}"' for p in sorted(common)) + "]")
    first_table = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    return "\n".join(lines[:first_table] + extra + [""] + lines[first_table:]) + "\n"


def _run(cmd: list[str], **kwargs) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, **kwargs)


def build_muslin_wheel(out_dir: str, python: str) -> str:
    # --no-build-isolation: the build requirements (scikit-build-core, pybind11, cmeel-*) are
    # expected in `python`'s environment, as for the editable development install.
    _run([python, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", out_dir, REPO_ROOT])
    wheels = glob.glob(os.path.join(out_dir, "muslin-*.whl"))
    if not wheels:
        raise SystemExit(f"pip wheel wrote no muslin wheel to {out_dir}")
    return max(wheels, key=os.path.getmtime)


def download_runtime_dependencies(out_dir: str, python: str, wheel: str) -> list[str]:
    match = _WHEEL_NAME.match(os.path.basename(wheel))
    cmd = [python, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "-d", out_dir]
    # A portable (manylinux, macosx, win) wheel: fetch dependencies for its platform. A local build
    # (tag linux_*) is for this machine: pip's own tags for `python` are the right ones.
    if match and match["plat"] != "any" and not match["plat"].startswith("linux_"):
        cmd += [f"--python-version={match['py'].removeprefix('cp')}"]
        cmd += [f"--platform={tag}" for tag in match["plat"].split(".")]
    _run(cmd + list(RUNTIME_DEPENDENCIES))
    return sorted(p for p in glob.glob(os.path.join(out_dir, "*.whl")) if os.path.abspath(p) != os.path.abspath(wheel))


def _bpy_extension_tool() -> str | None:
    spec = importlib.util.find_spec("bpy")
    for location in (spec.submodule_search_locations or []) if spec else []:
        found = glob.glob(os.path.join(location, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
        if found:
            return found[0]
    return None


def build_zip(stage: str, output_dir: str, blender: str | None) -> None:
    blender = blender or shutil.which("blender")
    if blender:
        _run([blender, "--factory-startup", "--command", "extension", "build",
              "--source-dir", stage, "--output-dir", output_dir])
        return
    tool = _bpy_extension_tool()
    if tool:
        _run([sys.executable, tool, "build", "--source-dir", stage, "--output-dir", output_dir])
        return
    raise SystemExit("no Blender found to build the extension: pass --blender PATH, put blender on PATH, "
                     "or install the bpy module (pip install bpy) into this Python")


def check_python_tag(wheel: str) -> None:
    match = _WHEEL_NAME.match(os.path.basename(wheel))
    want = "cp{}{}".format(*BLENDER_PYTHON)
    if match and match["py"].startswith("cp") and match["py"] != want:
        print(f"warning: {os.path.basename(wheel)} is for {match['py']}, but Blender 4.2-5.0 runs Python "
              f"{BLENDER_PYTHON[0]}.{BLENDER_PYTHON[1]} ({want}); it will not import there. "
              "Build it with a Python 3.11 (--python).", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--wheel", action="append", default=[], metavar="WHL",
                        help="bundle this wheel instead of building the muslin one (repeatable)")
    parser.add_argument("--no-wheels", action="store_true",
                        help="bundle no wheels: muslin must already be importable in Blender's Python")
    parser.add_argument("--no-deps", action="store_true",
                        help="do not download the engine's runtime dependency wheels (cmeel-metis, cmeel-gklib)")
    parser.add_argument("--python", default=sys.executable, help="Python that builds/downloads wheels (3.11)")
    parser.add_argument("--blender", help="Blender executable used to build the zip")
    parser.add_argument("--output-dir", default=os.path.join(REPO_ROOT, "dist"), help="where the .zip goes")
    args = parser.parse_args(argv)

    os.makedirs(args.output_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="muslin-extension-") as tmp:
        stage = os.path.join(tmp, "muslin")
        shutil.copytree(ADDON_DIR, stage, ignore=shutil.ignore_patterns(
            "__pycache__", "*.pyc", "*.zip", "wheels", *NOT_IN_EXTENSION))
        wheels: list[str] = []
        if not args.no_wheels:
            download = os.path.join(tmp, "download")
            os.makedirs(download)
            # A wheel built here is kept in the output folder, for reuse with --wheel.
            wheels = [os.path.abspath(w) for w in args.wheel] or [build_muslin_wheel(args.output_dir, args.python)]
            if not args.no_deps:
                wheels += download_runtime_dependencies(download, args.python, wheels[0])
            for wheel in wheels:
                check_python_tag(wheel)
            os.makedirs(os.path.join(stage, "wheels"))
            for wheel in wheels:
                shutil.copy2(wheel, os.path.join(stage, "wheels"))
        manifest_path = os.path.join(stage, "blender_manifest.toml")
        with open(manifest_path, encoding="utf-8") as f:
            manifest = f.read()
        with open(manifest_path, "w", encoding="utf-8") as f:
            f.write(staged_manifest(manifest, [os.path.basename(w) for w in wheels]))
        build_zip(stage, os.path.abspath(args.output_dir), args.blender)
    for path in sorted(glob.glob(os.path.join(args.output_dir, "muslin-*.zip"))):
        with zipfile.ZipFile(path) as z:
            print(f"built {path} ({len(z.namelist())} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
