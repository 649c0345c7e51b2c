"""``auv-gym view FILE…``: open Rerun recordings in the viewer (offline replay).

``--web`` serves Rerun's web viewer from here instead of opening a window: on
``localhost`` only unless ``--bind`` names another address (e.g. ``0.0.0.0`` for every
interface), the page on ``--port`` (9090) and the data on ``--grpc-port`` (9876); it prints
the address to open, ``http://localhost:9090/?url=rerun+http://localhost:9876/proxy`` (the
page alone shows no recording). Where no display is available (Linux without
``DISPLAY``/``WAYLAND_DISPLAY``) and ``--web`` is not given it says so in one line on
stderr, prints on stdout the command to run on a machine that has one, and exits 1; so
does any viewer that could not start or failed. A recording left ``.partial`` by a killed
writer is first recovered (its flushed prefix, :func:`auv_gym.rerun_log.recover`) into
``<name>.recovered.rrd``.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="open .rrd recordings in the Rerun viewer",
        description="Open Rerun recordings (.rrd, written by the env, simulate, estimation, "
                    "training) in the Rerun viewer of the installed rerun-sdk (the version "
                    "that wrote them). --web serves the web viewer instead (on 127.0.0.1 "
                    "unless --bind says otherwise) and prints the address to open. Without a "
                    "display and without --web, say so, print the command to run elsewhere "
                    "and exit 1 (as when the viewer cannot start or fails). A .partial file "
                    "(writer killed) is recovered first.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help=".rrd recordings to open")
    p.add_argument("--print-only", action="store_true",
                   help="print the viewer command instead of running it")
    p.add_argument("--web", action="store_true",
                   help="serve the web viewer over HTTP from this machine instead of opening a "
                        "window (works headless); open the address it prints")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                   help="IP address --web listens on (default 127.0.0.1: this machine only; "
                        "0.0.0.0 or :: for every interface, reachable by anyone who can reach "
                        "this machine)")
    p.add_argument("--port", default="9090", metavar="PORT",
                   help="HTTP port of the --web page (default 9090)")
    p.add_argument("--grpc-port", default="9876", metavar="PORT",
                   help="port of the --web data stream the page connects to (default 9876)")
    p.set_defaults(run=run)


def has_display() -> bool:
    """Whether a native viewer window can open here (see :func:`auv_gym.rendering.has_display`)."""
    from auv_gym.rendering import has_display as display

    return display()


def launch(cmd: Sequence[str]) -> int:
    """Run the viewer and wait for it (tests replace this). Returns its exit status.

    Ctrl-C (SIGINT) or SIGTERM stops it, viewer included (never left running on its own),
    and counts as a normal end (0): that is how a ``--web`` server is stopped.
    """
    proc = subprocess.Popen(list(cmd))

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, stop) if main else None
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        return 0
    finally:
        if main:
            signal.signal(signal.SIGTERM, old)


def web_url(bind: str, port: int, grpc_port: int) -> str:
    """The address that opens the served recordings (the page with its data stream)."""
    ip = ipaddress.ip_address(bind)
    host = "localhost" if ip.is_loopback or ip.is_unspecified else (
        f"[{bind}]" if ip.version == 6 else bind)
    return f"http://{host}:{port}/?url=rerun+http://{host}:{grpc_port}/proxy"


def _port(option: str, text: str) -> int:
    from auv_gym.cli import UsageError, positive_int

    port = positive_int(option, text)
    if port > 65535:
        raise UsageError(f"{option}: must be <= 65535, got {port}")
    return port


def _bind(text: str) -> str:
    from auv_gym.cli import UsageError

    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise UsageError(f"--bind: not an IP address: {text!r} (e.g. 127.0.0.1, 0.0.0.0, ::)"
                         ) from None


def _recover_target(path: Path) -> Path:
    from auv_gym.rerun_log import final_name

    stem = final_name(path).removesuffix(".rrd")  # also a writer's temporary name
    out = path.with_name(f"{stem}.recovered.rrd")
    if os.access(path.parent, os.W_OK):
        return out
    return Path(tempfile.mkdtemp(prefix="auv_gym_view_")) / out.name


def resolve_files(files: Sequence[str]) -> list[Path]:
    """Check every FILE (exit 2 naming it), recovering partial recordings."""
    from auv_gym.cli import UsageError
    from auv_gym.rerun_log import PARTIAL_SUFFIX, recover, whole_frames_length

    out = []
    for name in files:
        path = Path(name)
        if not path.exists():
            raise UsageError(f"FILE: no such file: {name}")
        if not path.is_file():
            raise UsageError(f"FILE: not a file: {name}")
        try:
            _, finished = whole_frames_length(path)
        except ValueError:
            raise UsageError(f"FILE: not a Rerun .rrd recording: {name}") from None
        except OSError as e:
            raise UsageError(f"FILE: cannot read {name}: {e.strerror}") from None
        if path.name.endswith(PARTIAL_SUFFIX) or not finished:
            target = _recover_target(path)
            try:
                recover(path, target)
            except (RuntimeError, ValueError) as e:
                raise UsageError(f"FILE: cannot recover the partial recording {name}: {e}"
                                 ) from None
            print(f"{name}: incomplete recording (its writer did not finish); "
                  f"recovered what was flushed into {target}", file=sys.stderr)
            path = target
        out.append(path.resolve())
    return out


def run(args: argparse.Namespace) -> int:
    from auv_gym.rerun_log import RERUN_VERSION, rerun_executable

    port = _port("--port", args.port)
    grpc_port = _port("--grpc-port", args.grpc_port)
    if port == grpc_port:
        from auv_gym.cli import UsageError

        raise UsageError(f"--grpc-port: must differ from --port ({port})")
    bind = _bind(args.bind)
    paths = resolve_files(args.files)
    quoted = " ".join(shlex.quote(str(p)) for p in paths)
    try:
        exe = str(rerun_executable())
    except RuntimeError as e:
        print(f"view: cannot open a viewer: {e}", file=sys.stderr)
        return 1
    if args.web:
        # --serve-web: serve the page and the data, open no browser here (--web-viewer would)
        cmd = [exe, "--serve-web", "--bind", bind, "--web-viewer-port", str(port),
               "--port", str(grpc_port), *map(str, paths)]
    else:
        cmd = [exe, *map(str, paths)]
    if args.print_only:
        print(shlex.join(cmd))
        return 0
    if not args.web and not has_display():
        opts = "".join(f" {o} {v}" for o, v, d in (("--port", port, 9090),
                                                    ("--grpc-port", grpc_port, 9876)) if v != d)
        print("view: no display here (DISPLAY and WAYLAND_DISPLAY are unset), no viewer opened: "
              f"serve the web viewer with `auv-gym view --web{opts} {quoted}` and open "
              f"{web_url('127.0.0.1', port, grpc_port)} (from another machine: ssh -L "
              f"{port}:localhost:{port} -L {grpc_port}:localhost:{grpc_port} first), or run the "
              f"command below where there is a display (pip install rerun-sdk=={RERUN_VERSION})",
              file=sys.stderr)
        print(f"rerun {quoted}")
        return 1
    if args.web:
        print(f"view: serving {len(paths)} recording(s) on {bind}; open "
              f"{web_url(bind, port, grpc_port)} (Ctrl-C stops)", file=sys.stderr)
    try:
        rc = launch(cmd)
    except OSError as e:
        print(f"view: cannot start the viewer {exe}: {e.strerror or e}", file=sys.stderr)
        return 1
    if rc != 0:
        what = "web viewer server" if args.web else "viewer"
        print(f"view: the Rerun {what} exited with status {rc}: no viewer opened"
              + (f" (is port {port} or {grpc_port} in use?)" if args.web else ""),
              file=sys.stderr)
        return 1
    return 0
