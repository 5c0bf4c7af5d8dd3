# Wheels and Blender extension zips for Linux, macOS and Windows (tools/build_extension.py).
#
# The extension serves the platform its bundled muslin wheel was built for, so each platform's zip
# is built from that platform's wheel. cibuildwheel builds cp311 only: Blender 4.2 to 5.0 run
# Python 3.11. Wheels are repaired by cibuildwheel's defaults (auditwheel on Linux, delocate on
# macOS, delvewheel on Windows), so they bundle METIS, GKlib and the OpenMP runtime and the zips
# need no cmeel wheels beside them (--no-deps).
#
# Not run by this project yet: its machines are Linux only. Windows: PyPI has no cmeel-metis
# wheel for Windows, so that job installs METIS with vcpkg; pyproject.toml's build requirements
# still name cmeel-metis, so it is expected to fail until they get a `sys_platform != "win32"`
# marker (continue-on-error keeps it from hiding the others).
name: wheels

on:
  workflow_dispatch:
  push:
    tags: ["v*"]

jobs:
  wheels:
    name: wheel ${{ matrix.os }} ${{ matrix.arch }}
    runs-on: ${{ matrix.os }}
    continue-on-error: ${{ matrix.os == 'windows-2022' }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - { os: ubuntu-22.04, arch: x86_64, platform: linux-x64 }
          - { os: macos-14, arch: arm64, platform: macos-arm64 }
          - { os: macos-13, arch: x86_64, platform: macos-x64 }
          - { os: windows-2022, arch: AMD64, platform: windows-x64 }
    steps:
      - uses: actions/checkout@v4
      - name: OpenMP runtime (macOS)
        if: runner.os == 'macOS'
        run: brew install libomp
      - name: METIS (Windows, no cmeel-metis wheel)
        if: runner.os == 'Windows'
        run: vcpkg install metis:x64-windows
      - uses: pypa/cibuildwheel@v2.22
        env:
          CIBW_BUILD: cp311-*
          CIBW_SKIP: "*-musllinux_*"
          CIBW_ARCHS: ${{ matrix.arch }}
          CIBW_MANYLINUX_X86_64_IMAGE: manylinux_2_28
          # the engine defaults to x86-64-v3 (AVX2+FMA); Apple silicon builds natively
          CIBW_ENVIRONMENT_MACOS: OpenMP_ROOT=$(brew --prefix libomp) MACOSX_DEPLOYMENT_TARGET=11.0
          CIBW_ENVIRONMENT_WINDOWS: CMAKE_PREFIX_PATH=C:/vcpkg/installed/x64-windows
          CIBW_REPAIR_WHEEL_COMMAND_WINDOWS: "pip install delvewheel && delvewheel repair --add-path C:/vcpkg/installed/x64-windows/bin -w {dest_dir} {wheel}"
          CIBW_TEST_REQUIRES: pytest
          CIBW_TEST_COMMAND: python -c "import muslin; print(muslin.material_presets())"
        with:
          output-dir: wheelhouse
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Extension zip
        shell: bash
        run: |
          python -m pip install "bpy==5.0.1" || echo "no bpy for this platform: build_extension.py writes the zip itself"
          python tools/build_extension.py --wheel wheelhouse/muslin-*.whl --no-deps --output-dir dist
          mv dist/muslin-*.zip "dist/muslin-${{ matrix.platform }}.zip"
      - uses: actions/upload-artifact@v4
        with:
          name: muslin-${{ matrix.platform }}
          path: |
            wheelhouse/*.whl
            dist/muslin-*.zip
