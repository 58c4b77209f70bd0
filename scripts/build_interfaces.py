"""Build the cml_maze_interfaces package (ament_cmake + rosidl) into the venv, so that the
venv's Python imports cml_maze_interfaces with nothing sourced. Run by scripts/setup_env.sh
with the venv's Python; rebuilds only when the package's files (or this script) changed.

The PyPI wheels' exported CMake files name the Python and numpy include directories of the
machine that built them; each run points them at this venv's own first."""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'cml_maze_interfaces'
PREFIX = Path(sys.prefix)
BUILD = PREFIX / 'build' / 'cml_maze_interfaces'
STAMP = PREFIX / '.cml_maze_interfaces_built'
EXPORT_GLOB = 'share/*/cmake/*__rosidl_generator_pyExport.cmake'
INCLUDES = re.compile(r'INTERFACE_INCLUDE_DIRECTORIES "[^"]*python3\.\d+[^"]*"')


def fingerprint() -> str:
    digest = hashlib.sha256()
    for path in sorted(p for p in PKG.rglob('*') if p.is_file()) + [Path(__file__).resolve()]:
        digest.update(str(path.relative_to(ROOT)).encode())
        digest.update(path.read_bytes())
    digest.update(sys.version.encode())
    return digest.hexdigest()


def repoint_exports() -> int:
    """Point every wheel's *__rosidl_generator_pyExport.cmake at this Python and numpy."""
    import numpy
    want = (f'INTERFACE_INCLUDE_DIRECTORIES "{sysconfig.get_paths()["include"]};'
            f'{numpy.get_include()}"')
    changed = 0
    for path in PREFIX.glob(EXPORT_GLOB):
        text = path.read_text()
        new = INCLUDES.sub(want, text)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


def built() -> bool:
    try:
        out = subprocess.run([sys.executable, '-c',
                              'from cml_maze_interfaces.action import RunPolicy; '
                              'from cml_maze_interfaces.msg import Status'],
                             capture_output=True, timeout=60)
    except subprocess.TimeoutExpired:
        return False
    return out.returncode == 0


def build():
    cmake = shutil.which('cmake')
    if cmake is None:
        raise SystemExit('error: cmake is not installed (apt-get install -y cmake g++)')
    env = dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX), CMAKE_PREFIX_PATH=str(PREFIX),
               PATH=f'{PREFIX / "bin"}{os.pathsep}{os.environ.get("PATH", "")}')
    configure = [cmake, '-S', str(PKG), '-B', str(BUILD), '-DCMAKE_BUILD_TYPE=Release',
                 f'-DCMAKE_INSTALL_PREFIX={PREFIX}', f'-DPython3_EXECUTABLE={sys.executable}',
                 '-DBUILD_TESTING=OFF', '-Wno-dev']
    for cmd in (configure, [cmake, '--build', str(BUILD), '-j', str(os.cpu_count() or 2)],
                [cmake, '--install', str(BUILD)]):
        run = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if run.returncode != 0:
            sys.stderr.write(run.stdout[-4000:] + run.stderr[-4000:])
            raise SystemExit(f'error: building cml_maze_interfaces failed at: {" ".join(cmd[:2])}')


def main() -> int:
    want = fingerprint()
    if STAMP.is_file() and STAMP.read_text().strip() == want and built():
        return 0
    start = time.monotonic()
    repoint_exports()
    build()
    if not built():
        raise SystemExit('error: cml_maze_interfaces was built but does not import')
    STAMP.write_text(want + '\n')
    print(f'built cml_maze_interfaces into {PREFIX} in {time.monotonic() - start:.0f} s',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
