"""Package the Muslin Blender extension as an installable .zip, with the engine as a bundled wheel.

From a fresh Python 3.11 venv (pip fetches the build requirements; a C++17 compiler is needed):

    python3.11 -m venv .venv-ext && .venv-ext/bin/pip install auditwheel patchelf \
        && .venv-ext/bin/python tools/build_extension.py                 # writes dist/muslin-0.1.0.zip

    python tools/build_extension.py --wheel dist/muslin-0.1.0-cp311-cp311-manylinux_2_34_x86_64.whl --no-deps
    python tools/build_extension.py --no-wheels          # add-on only: muslin already in Blender's Python

What it does:
1. copies the add-on, addon/muslin/blender (without the modules that serve only the wheel's
   command line, NOT_IN_EXTENSION), to a staging folder;
2. puts the wheels in its ./wheels/:
   - the muslin wheel: ``--wheel``, or built with ``pip wheel`` into the output folder (kept for
     reuse), in pip's isolated build environment (``--no-build-isolation`` uses this Python's
     installed build requirements instead, as the editable development install does). On Linux,
     where ``auditwheel`` is installed, the wheel is repaired into a ``manylinux`` one that bundles
     libmetis, libGKlib and libgomp (the tag is the oldest glibc this machine's build allows:
     manylinux_2_34 on the build machine; a ``--wheel`` with a local ``linux_*`` tag is repaired
     too); without auditwheel it keeps the ``linux_x86_64`` tag and runs on machines like this one only;
   - the engine's compiled runtime dependencies, cmeel-metis and cmeel-gklib (the shared METIS
     libraries the module finds through its RPATH), fetched with ``pip download`` unless
     ``--no-deps`` or the wheel was repaired (it bundles them);
   - not numpy: Blender ships it;
3. lists them, and the platforms they run on, in the staged blender_manifest.toml;
4. builds ``<output-dir>/muslin-<version>.zip`` with Blender's own extension builder, which
   validates the manifest: ``blender --command extension build`` (``--blender PATH``, or
   ``blender`` on PATH), else the same tool shipped inside the ``bpy`` module, else (no Blender
   at all) writes the zip itself after checking the manifest's required fields.

The zip serves the platform its muslin wheel was built for (``platforms`` in the manifest). For
macOS and Windows, build the wheel there (``.github/workflows/wheels.yml`` does it with
cibuildwheel) and pass it with ``--wheel ... --no-deps``.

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


#: Import names of pyproject.toml's [build-system] requires, for --no-build-isolation.
BUILD_MODULES = {"scikit_build_core": "scikit-build-core", "pybind11": "pybind11", "cmeel": "cmeel-eigen cmeel-metis"}


def missing_build_modules(python: str) -> list[str]:
    """The pip names of build requirements ``python`` cannot import."""
    missing = []
    for module, package in BUILD_MODULES.items():
        probe = subprocess.run([python, "-c", f"import {module}"], capture_output=True)
        if probe.returncode != 0:
            missing.append(package)
    return missing


def build_muslin_wheel(out_dir: str, python: str, isolated: bool = True) -> str:
    cmd = [python, "-m", "pip", "wheel", "--no-deps", "-w", out_dir, REPO_ROOT]
    if not isolated:
        # The build requirements must then be in `python`'s environment, as for the editable install.
        if missing := missing_build_modules(python):
            raise SystemExit(f"--no-build-isolation: {python} lacks the build requirements {', '.join(missing)}; "
                             f"install them with `{python} -m pip install {' '.join(missing)}`, or drop "
                             "--no-build-isolation to let pip fetch them into an isolated build environment")
        cmd.insert(4, "--no-build-isolation")
    _run(cmd)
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


def _runtime_library_dir(dependency_wheels: list[str], into: str) -> str:
    """Unpack the cmeel wheels' shared libraries into ``into``/lib (for auditwheel to find)."""
    for wheel in dependency_wheels:
        with zipfile.ZipFile(wheel) as z:
            for name in z.namelist():
                if "/lib/" in name and ".so" in os.path.basename(name):
                    target = os.path.join(into, "lib", os.path.basename(name))
                    os.makedirs(os.path.dirname(target), exist_ok=True)
                    with z.open(name) as src, open(target, "wb") as dst:
                        shutil.copyfileobj(src, dst)
    return os.path.join(into, "lib")


def repair_wheel(wheel: str, out_dir: str, python: str, library_dir: str) -> str | None:
    """``auditwheel repair`` ``wheel`` into a manylinux wheel (bundling METIS, GKlib and libgomp);
    the repaired wheel's path, or None (with the reason printed) when auditwheel is missing or fails."""
    if subprocess.run([python, "-m", "auditwheel", "--version"], capture_output=True).returncode != 0:
        print(f"note: auditwheel is not installed in {python}: the zip keeps the local linux_x86_64 wheel, which "
              "runs on machines like this one only; `pip install auditwheel patchelf` for a manylinux wheel",
              file=sys.stderr)
        return None
    repaired_dir = os.path.join(out_dir, "repaired")
    os.makedirs(repaired_dir, exist_ok=True)
    # patchelf (a pip package) lives beside `python`, which need not be on PATH (a venv not activated)
    env = dict(os.environ, LD_LIBRARY_PATH=os.pathsep.join(
        p for p in (library_dir, os.environ.get("LD_LIBRARY_PATH", "")) if p),
        PATH=os.pathsep.join((os.path.dirname(os.path.abspath(python)), os.environ.get("PATH", ""))))
    print("+", python, "-m auditwheel repair -w", repaired_dir, wheel, flush=True)
    proc = subprocess.run([python, "-m", "auditwheel", "repair", "-w", repaired_dir, wheel], env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"note: auditwheel repair failed, keeping the local wheel:\n{proc.stderr[-2000:]}", file=sys.stderr)
        return None
    base = os.path.basename(wheel).split("-")[:2]
    repaired = [p for p in glob.glob(os.path.join(repaired_dir, "*.whl")) if os.path.basename(p).split("-")[:2] == base]
    return max(repaired, key=os.path.getmtime) if repaired else None


def _bpy_extension_tool() -> str | None:
    spec = importlib.util.find_spec("bpy")
    for location in (spec.submodule_search_locations or []) if spec else []:
        found = glob.glob(os.path.join(location, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
        if found:
            return found[0]
    return None


def build_zip(stage: str, output_dir: str, blender: str | None, use_blender: bool = True) -> None:
    if not use_blender:
        write_zip(stage, output_dir)
        return
    blender = blender or shutil.which("blender")
    if blender:
        _run([blender, "--factory-startup", "--command", "extension", "build",
              "--source-dir", stage, "--output-dir", output_dir])
        return
    tool = _bpy_extension_tool()
    if tool:
        _run([sys.executable, tool, "build", "--source-dir", stage, "--output-dir", output_dir])
        return
    print("note: no Blender found (--blender PATH, blender on PATH, or the bpy module): writing the zip "
          "directly; Blender validates the manifest when it installs it", file=sys.stderr)
    write_zip(stage, output_dir)


#: Manifest fields Blender's extension builder requires.
REQUIRED_MANIFEST_FIELDS = ("schema_version", "id", "version", "name", "tagline", "maintainer", "type",
                            "blender_version_min", "license")


def write_zip(stage: str, output_dir: str) -> str:
    """The extension zip as Blender's builder lays it out (the add-on's files at the zip's root),
    for machines without Blender; the manifest's required fields are checked first."""
    import tomllib

    with open(os.path.join(stage, "blender_manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    if missing := [k for k in REQUIRED_MANIFEST_FIELDS if k not in manifest]:
        raise SystemExit(f"blender_manifest.toml lacks {', '.join(missing)}")
    excluded = manifest.get("build", {}).get("paths_exclude_pattern", [])
    path = os.path.join(output_dir, f"{manifest['id']}-{manifest['version']}.zip")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for folder, dirs, files in os.walk(stage):
            dirs[:] = sorted(d for d in dirs if f"{d}/" not in excluded)
            for name in sorted(files):
                full = os.path.join(folder, name)
                relative = os.path.relpath(full, stage).replace(os.sep, "/")
                if f"/{relative}" in excluded or any(name.endswith(p.lstrip("*")) for p in excluded if p.startswith("*")):
                    continue
                z.write(full, relative)
    return path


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
    parser.add_argument("--no-build-isolation", action="store_true",
                        help="build the muslin wheel with the build requirements installed in --python "
                        "(default: pip fetches them into an isolated build environment)")
    parser.add_argument("--no-repair", action="store_true",
                        help="keep the local linux wheel instead of auditwheel-repairing it into a manylinux one")
    parser.add_argument("--blender", help="Blender executable used to build the zip")
    parser.add_argument("--no-blender", action="store_true",
                        help="write the zip directly instead of with Blender's extension builder")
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
            wheels = [os.path.abspath(w) for w in args.wheel] or [
                build_muslin_wheel(args.output_dir, args.python, isolated=not args.no_build_isolation)]
            dependencies = [] if args.no_deps else download_runtime_dependencies(download, args.python, wheels[0])
            local = (_WHEEL_NAME.match(os.path.basename(wheels[0])) or {"plat": ""})["plat"].startswith("linux_")
            if local and sys.platform.startswith("linux") and not args.no_repair:
                repaired = repair_wheel(wheels[0], args.output_dir, args.python,
                                        _runtime_library_dir(dependencies, os.path.join(tmp, "runtime")))
                if repaired is not None:  # it bundles METIS and GKlib
                    wheels, dependencies = [repaired], []
            wheels += dependencies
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
        build_zip(stage, os.path.abspath(args.output_dir), args.blender, use_blender=not args.no_blender)
    for path in sorted(glob.glob(os.path.join(args.output_dir, "muslin-*.zip"))):
        with zipfile.ZipFile(path) as z:
            print(f"built {path} ({len(z.namelist())} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
