"""Running the `muslin` command line in a subprocess, with the package under test importable."""
import os
import subprocess
import sys
from pathlib import Path

import muslin


def run_muslin(*args):
    """`python -m muslin ARGS` with the package under test importable."""
    package_root = str(Path(list(muslin.__path__)[0]).parent)
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([package_root, os.environ.get("PYTHONPATH", "")])
    )
    return subprocess.run(
        [sys.executable, "-m", "muslin", *args], capture_output=True, text=True, env=env
    )
