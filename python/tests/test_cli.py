"""`python -m helio_client ADDR METHOD [PARAMS]`: the result as JSON, errors on stderr with
exit status 1."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT, T, cpp_query


def run(*args):
    return subprocess.run([sys.executable, "-m", "helio_client", *args], cwd=ROOT / "python",
                          capture_output=True, text=True, timeout=60)


def test_cli_prints_the_result(server, world):
    p = run(server.tcp, "sunlit", json.dumps({"points": [[0, 0, 80], [1, 2, 3]], "time": T}))
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == cpp_query(server.tcp, "sunlit", 0, 0, 80, 1, 2, 3, time=T)
    (world / "info_params.json").write_text("{}")
    p = run(server.unix, "info", "@" + str(world / "info_params.json"))
    assert p.returncode == 0 and json.loads(p.stdout)["bundle"]["kind"] == "bundle"


def test_cli_token_and_errors(token_server, world):
    p = run(token_server.tcp, "hello", "--token-file", str(world / "token.txt"))
    assert p.returncode == 0 and json.loads(p.stdout)["authenticated"] is True
    p = run(token_server.tcp, "info", "--token-file", str(world / "wrong_token.txt"))
    assert p.returncode == 1 and p.stderr.startswith("error -32001: ")
    p = run(token_server.tcp, "teleport", "--token-file", str(world / "token.txt"))
    assert p.returncode == 1 and p.stderr.startswith("error -32601: ")
    p = run("127.0.0.1:1", "info")
    assert p.returncode == 1 and "cannot connect" in p.stderr
