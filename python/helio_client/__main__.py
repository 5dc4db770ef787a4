"""``python -m helio_client ADDR METHOD [PARAMS_JSON]``: one request, the result as JSON.

    python -m helio_client 127.0.0.1:7531 sunlit '{"point":[0,0,80],"time":"2026-06-21T16:00:00Z"}'
    python -m helio_client unix:/tmp/helio.sock info --token-file token.txt

Exit status 0 with the result on stdout; 1 with ``error CODE: MESSAGE`` on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys

from .client import Client
from .errors import HelioError


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m helio_client", description=__doc__.splitlines()[0])
    ap.add_argument("address", help="HOST:PORT or unix:PATH")
    ap.add_argument("method", help="a protocol method (hello, info, sun, sunlit, plan, ...)")
    ap.add_argument("params", nargs="?", help="the params object as JSON, or @FILE to read it")
    ap.add_argument("--token-file", help="file whose first line is the server's token")
    args = ap.parse_args(argv)
    try:
        params = None
        if args.params:
            text = args.params
            if text.startswith("@"):
                with open(text[1:], encoding="utf-8") as f:
                    text = f.read()
            params = json.loads(text)
        token = None
        if args.token_file:
            with open(args.token_file, encoding="utf-8") as f:
                token = f.readline().rstrip("\r\n ")
        with Client(args.address, token=token) as c:
            result = c.server_hello.raw if args.method == "hello" else c.call(args.method, params)
    except HelioError as e:
        print(f"error {e.code}: {e.message}" if e.code is not None else f"error: {e.message}",
              file=sys.stderr)
        return 1
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
