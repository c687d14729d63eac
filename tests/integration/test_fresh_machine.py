"""The README's first command on a fresh machine: a fresh clone, a fresh virtual environment,
no offscreen OpenGL library (OSMesa hidden), and the command exactly as the README prints it.
It must install, run the demo, exit 0 and leave a report that says what it could not draw."""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEMO_MB = 100.0


def first_command() -> str:
    """The quick start's first command, from README.md (its comment dropped)."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", text, re.S).group(1)
    return block.splitlines()[0].split("#")[0].strip()


def osmesa_files() -> list[str]:
    """The OSMesa libraries the dynamic linker knows of (real files, links resolved)."""
    ldconfig = shutil.which("ldconfig") or "/sbin/ldconfig"
    listing = subprocess.run([ldconfig, "-p"], capture_output=True, text=True).stdout
    paths = {os.path.realpath(line.split("=>")[-1].strip())
             for line in listing.splitlines() if "libOSMesa" in line}
    return sorted(p for p in paths if os.path.isfile(p))


def without_osmesa(command: str) -> list[str]:
    """``command`` in a shell that sees no OSMesa: each library file is covered by an empty
    file in a mount namespace of its own (root, or an unprivileged user namespace)."""
    hidden = osmesa_files()
    if not hidden:
        return ["bash", "-c", command]
    unshare = shutil.which("unshare")
    assert unshare, "OSMesa is installed and cannot be hidden: no unshare here"
    mounts = " && ".join(f"mount --bind /dev/null {path}" for path in hidden)
    user = [] if os.geteuid() == 0 else ["--map-root-user"]
    return [unshare, "--mount", "--propagation", "private", *user, "bash", "-c",
            f"{mounts} && {command}"]


def folder_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def test_the_readme_names_one_install_and_the_demo():
    assert first_command() == "python3 -m pip install -e . && forcer demo"


@pytest.mark.slow
def test_the_first_command_works_on_a_fresh_machine_without_offscreen_rendering(tmp_path):
    clone, venv = tmp_path / "forcer", tmp_path / "venv"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env['PATH']}"
    # the hiding works: no OSMesa library can be loaded in the namespace
    probe = subprocess.run(without_osmesa(
        "python3 -c \"import ctypes, ctypes.util; ctypes.CDLL(ctypes.util.find_library"
        "('OSMesa') or 'libOSMesa.so.8')\""), cwd=clone, env=env, capture_output=True)
    assert probe.returncode != 0
    start = time.monotonic()
    done = subprocess.run(without_osmesa(first_command()), cwd=clone, env=env,
                          capture_output=True, text=True, timeout=1800)
    wall = time.monotonic() - start
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    out = clone / "forcer-demo"
    print(f"\nfresh machine: install and demo {wall:.0f} s, demo folder "
          f"{folder_mb(out):.1f} MB")
    assert "refuel.gif left out: offscreen rendering is not available" in done.stderr
    assert folder_mb(out) <= DEMO_MB
    page = (out / "report.html").read_text()
    # said where the video would be, not only in the folded summary
    note = re.search(r'<p class="missing">(refuel\.gif left out: offscreen rendering is not '
                     r'available[^<]*)</p>', page)
    assert note and "libosmesa6" in note.group(1)
    assert (out / "sweep-refuel" / "sweep.json").is_file()
    assert not (out / "refuel" / "refuel.gif").exists()
    assert "open " in done.stdout and "report.html" in done.stdout.splitlines()[-1]
