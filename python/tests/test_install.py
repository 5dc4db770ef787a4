"""`pip install ./python` works offline with Debian's interpreter (docs/python.md): in a
fresh venv, with PyPI unreachable (pip is pointed at an address that refuses connections),
and the installed package imports from the venv and has its console script."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from conftest import ROOT


def test_pip_install_offline_into_a_fresh_venv(tmp_path):
    venv = tmp_path / "venv"
    # --without-pip: the venv's `python -m pip` is Debian's pip 23 from the system
    # site-packages (a venv with its own copy of pip takes ~25 s more to create here).
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip",
                    str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    # A copy of the source: pip must not need (or write) anything in the repository.
    src = tmp_path / "python"
    shutil.copytree(ROOT / "python", src, ignore=shutil.ignore_patterns(
        "__pycache__", "tests", "*.egg-info", "build"))
    env = {**os.environ, "PIP_INDEX_URL": "http://127.0.0.1:9/simple", "PIP_NO_CACHE_DIR": "1",
           "PIP_DISABLE_PIP_VERSION_CHECK": "1", "PIP_RETRIES": "0", "PIP_TIMEOUT": "2"}
    p = subprocess.run([str(py), "-m", "pip", "install", str(src)], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Successfully installed helio-client-0.1.0" in p.stdout
    assert "pip 23." in subprocess.run([str(py), "-m", "pip", "--version"], capture_output=True,
                                       text=True, check=True).stdout
    code = ("import sys, helio_client, helio_client.client\n"
            "assert helio_client.__file__.startswith(sys.prefix), helio_client.__file__\n"
            "print(helio_client.__version__, helio_client.Client.__name__)\n")
    out = subprocess.run([str(py), "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "0.1.0 Client"
    cli = subprocess.run([str(venv / "bin" / "helio-client"), "--help"], capture_output=True,
                         text=True, timeout=60)
    assert cli.returncode == 0, cli.stderr
    assert "HOST:PORT or unix:PATH" in cli.stdout
    p = subprocess.run([str(py), "-m", "pip", "uninstall", "-y", "helio-client"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
