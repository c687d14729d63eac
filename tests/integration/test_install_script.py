"""scripts/install-system-packages, run against stand-in commands on a PATH of our own: it does
nothing when OSMesa is there, installs it as root or through sudo, and otherwise says what to
install by hand."""

import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "install-system-packages"
BASH = shutil.which("bash")
pytestmark = pytest.mark.skipif(BASH is None or shutil.which("grep") is None,
                                reason="needs bash and grep")


def _run(tmp_path, *, osmesa: bool, uid: int, sudo: bool, apt: bool = True):
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    log = tmp_path / "log"

    def tool(name, body):
        (bin_ / name).write_text(f"#!/bin/sh\n{body}\n")
        (bin_ / name).chmod(0o755)

    tool("ldconfig", "echo '\tlibOSMesa.so.8 (libc6,x86-64) => /x/libOSMesa.so.8'" if osmesa
         else "exit 0")
    tool("id", f"echo {uid}")
    (bin_ / "grep").symlink_to(shutil.which("grep"))
    if apt:
        tool("apt-get", f'echo "apt-get $*" >> {log}')
    if sudo:
        tool("sudo", f'echo sudo >> {log}; "$@"')
    done = subprocess.run([BASH, str(SCRIPT)], env={"PATH": str(bin_)}, capture_output=True,
                          text=True)
    return done, (log.read_text().splitlines() if log.exists() else [])


def test_nothing_to_do_when_osmesa_is_there(tmp_path):
    done, calls = _run(tmp_path, osmesa=True, uid=1000, sudo=False)
    assert done.returncode == 0 and calls == [] and done.stderr == ""


def test_without_root_or_sudo_it_says_what_to_install(tmp_path):
    done, calls = _run(tmp_path, osmesa=False, uid=1000, sudo=False)
    assert done.returncode == 1 and calls == []
    assert len(done.stderr.splitlines()) == 1
    assert "libosmesa6" in done.stderr and "no sudo" in done.stderr
    assert "tests that render" in done.stderr and "command not found" not in done.stderr


def test_root_installs_directly(tmp_path):
    done, calls = _run(tmp_path, osmesa=False, uid=0, sudo=False)
    assert done.returncode == 0, done.stderr
    assert calls == ["apt-get update -qq", "apt-get install -y -qq libosmesa6"]


def test_a_user_with_sudo_installs_through_it(tmp_path):
    done, calls = _run(tmp_path, osmesa=False, uid=1000, sudo=True)
    assert done.returncode == 0, done.stderr
    assert calls == ["sudo", "apt-get update -qq", "sudo", "apt-get install -y -qq libosmesa6"]


def test_no_apt_get_says_what_to_install(tmp_path):
    done, calls = _run(tmp_path, osmesa=False, uid=0, sudo=False, apt=False)
    assert done.returncode == 1 and "libosmesa6" in done.stderr and "no apt-get" in done.stderr
