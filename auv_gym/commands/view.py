"""``auv-gym view FILE…``: open Rerun recordings in the viewer (offline replay).

Where no display is available (Linux without ``DISPLAY``/``WAYLAND_DISPLAY``) it says so on
stderr and prints, on stdout, the command to run on a machine that has one; ``--web``
serves the web viewer from here instead. A recording left ``.partial`` by a killed writer
is first recovered (its flushed prefix, :func:`auv_gym.rerun_log.recover`) into
``<name>.recovered.rrd``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="open .rrd recordings in the Rerun viewer",
        description="Open Rerun recordings (.rrd, written by the env, simulate, estimation, "
                    "training) in the Rerun viewer of the installed rerun-sdk (the version "
                    "that wrote them). Without a display, print the command to run elsewhere. "
                    "A .partial file (writer killed) is recovered first.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help=".rrd recordings to open")
    p.add_argument("--print-only", action="store_true",
                   help="print the viewer command instead of running it")
    p.add_argument("--web", action="store_true",
                   help="serve the web viewer over HTTP from this machine (works headless)")
    p.add_argument("--port", default="9090", metavar="PORT",
                   help="HTTP port of --web (default 9090)")
    p.set_defaults(run=run)


def has_display() -> bool:
    """Whether a native viewer window can open here."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def launch(cmd: Sequence[str]) -> int:
    """Run the viewer and wait for it (tests replace this)."""
    return subprocess.call(list(cmd))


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
    from auv_gym.cli import positive_int
    from auv_gym.rerun_log import RERUN_VERSION, rerun_executable

    port = positive_int("--port", args.port)
    if port > 65535:
        from auv_gym.cli import UsageError

        raise UsageError(f"--port: must be <= 65535, got {port}")
    paths = resolve_files(args.files)
    quoted = " ".join(shlex.quote(str(p)) for p in paths)
    if args.web:
        cmd = [str(rerun_executable()), "--web-viewer", "--web-viewer-port", str(port),
               *map(str, paths)]
    else:
        cmd = [str(rerun_executable()), *map(str, paths)]
    if args.print_only:
        print(shlex.join(cmd))
        return 0
    if not args.web and not has_display():
        print("no display available here (DISPLAY and WAYLAND_DISPLAY are unset): "
              f"copy the files to a machine with a display and rerun-sdk=={RERUN_VERSION} "
              f"(pip install rerun-sdk=={RERUN_VERSION}) and run the command below there; "
              f"or serve a web viewer from here with `auv-gym view --web {quoted}` and open "
              f"http://localhost:{port} (from afar: ssh -L {port}:localhost:{port} "
              f"-L 9876:localhost:9876, the viewer's data port)",
              file=sys.stderr)
        print(f"rerun {quoted}")
        return 0
    return launch(cmd)
