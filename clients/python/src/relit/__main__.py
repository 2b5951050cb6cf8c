"""``python -m relit``: a small command line over the client, for scripts and quick checks.

    python -m relit info
    python -m relit frame demo.exr --rig rig.json --out key.png
    python -m relit edit demo.exr --rig rig.json key intensity=30 color=[1,0.5,0.2] --out key.png
    python -m relit watch-job 3

The server is ``--address`` (``host:port`` or ``unix:/path``), else ``$RELIT_ADDRESS``, else
``127.0.0.1:7878``; the token comes from ``$RELIT_TOKEN`` as for :func:`relit.connect`. A
field's value is read as JSON (``30``, ``[1, 0.5, 0.2]``, ``true``, ``"map"``) and as text when
it is not JSON (``shadowmode=map``); ``field=clear`` clears it.

Exit codes: 0 done; 1 the server refused (the message names the code and what was wrong) or a
watched job failed; 2 bad arguments; 3 no connection to the server.
"""
import argparse
import json
import os
import pathlib
import sys
import time
from typing import Any, Dict, List, Optional

from . import CLEAR, RelitError, connect

EXIT_REFUSED, EXIT_USAGE, EXIT_CONNECT = 1, 2, 3


def _fields(pairs: List[str]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"{pair!r}: expected FIELD=VALUE")
        if text == "clear":
            out[name] = CLEAR
            continue
        try:
            out[name] = json.loads(text)
        except json.JSONDecodeError:
            out[name] = text
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m relit", description="The relit service from the command line.")
    p.add_argument("--address", default=os.environ.get("RELIT_ADDRESS", "127.0.0.1:7878"), help="host:port or unix:/path")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("info", help="the server's protocol version, name and device")
    for name, helptext in (("frame", "render one frame of a cache with a rig"), ("edit", "edit one light, then render")):
        c = sub.add_parser(name, help=helptext)
        c.add_argument("cache", help="the cache, a path under the server's root")
        c.add_argument("--rig", required=True, help="a rig file on this machine (docs/rig.md)")
        if name == "edit":
            c.add_argument("light", help="the light's name in the rig")
            c.add_argument("fields", nargs="+", metavar="FIELD=VALUE", help="rig fields, values as JSON")
        c.add_argument("--out", required=True, help="where to write the frame (.png or .exr)")
        c.add_argument("--exposure", type=float, default=0.0, help="stops")
        c.add_argument("--no-shadows", action="store_true", help="do not trace shadows")
        c.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for exact shadows")
    w = sub.add_parser("watch-job", help="print a job's progress until it ends")
    w.add_argument("job", type=int)
    return p


def _frame(client: Any, args: argparse.Namespace) -> int:
    fmt = "exr" if args.out.lower().endswith(".exr") else "png"
    if not args.out.lower().endswith((".png", ".exr")):
        print(f"relit: error: --out {args.out}: expected a .png or .exr file", file=sys.stderr)
        return EXIT_USAGE
    fields = _fields(args.fields) if args.command == "edit" else {}
    with client.open(args.cache, no_shadows=args.no_shadows) as s:
        s.set_rig(pathlib.Path(args.rig))
        if args.command == "edit":
            s.edit_fields(args.light, fields, ack=True)
        f = _settled(s, fmt, args.exposure, args.timeout)
        f.save(args.out)
    print(f"wrote {args.out} ({f.width}x{f.height} {f.format})")
    return 0


def _settled(session: Any, fmt: str, exposure: float, timeout: float) -> Any:
    """The first frame that is settled with every shadow exact (or off), or the last one when
    `timeout` seconds pass first (said on stderr)."""
    deadline = time.monotonic() + timeout
    while True:
        f = session.frame(fmt, exposure=exposure)
        if f.settled and all(s.state in ("SHADOW_EXACT", "SHADOW_OFF") for s in f.shadows):
            return f
        if time.monotonic() >= deadline:
            print(f"relit: warning: the frame is not settled after {timeout:g} s; writing it as it is", file=sys.stderr)
            return f
        time.sleep(0.05)


def _watch(client: Any, job: int) -> int:
    last = None
    for update in client.watch_job(job):
        line = f"job {update.id} {update.name!r}: {update.state} {update.frames_done}/{update.frames_total} frames, {update.seconds:.1f} s"
        if line != last:
            print(line, flush=True)
            last = line
        if update.ended:
            if update.error:
                print(f"relit: error: job {update.id}: {update.error}", file=sys.stderr)
            return 0 if update.done else EXIT_REFUSED
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "edit":
            _fields(args.fields)  # bad FIELD=VALUE pairs are usage errors, before connecting
    except ValueError as e:
        print(f"relit: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        client = connect(args.address, client="relit-cli")
    except RelitError as e:
        if e.code in ("CONNECTION", "TIMEOUT"):
            print(f"relit: error: cannot connect to {args.address}: {e.message}", file=sys.stderr)
            return EXIT_CONNECT
        print(f"relit: error: {args.address}: {e}", file=sys.stderr)  # refused: a wrong token, an old protocol
        return EXIT_REFUSED
    except (OSError, ValueError) as e:
        print(f"relit: error: cannot connect to {args.address}: {e}", file=sys.stderr)
        return EXIT_CONNECT
    try:
        with client:
            if args.command == "info":
                info = client.server_info
                print(f"server {info.server}, protocol {info.protocol_version}, device {info.device}")
                return 0
            if args.command == "watch-job":
                return _watch(client, args.job)
            return _frame(client, args)
    except RelitError as e:
        print(f"relit: error: {e}", file=sys.stderr)
        return EXIT_REFUSED
    except (OSError, ValueError) as e:
        print(f"relit: error: {e}", file=sys.stderr)
        return EXIT_REFUSED


if __name__ == "__main__":
    sys.exit(main())
