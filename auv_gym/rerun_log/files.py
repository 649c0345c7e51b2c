"""The rerun CLI, verification, and recovery of killed recordings."""

from __future__ import annotations

import contextlib
import os
import struct
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from auv_gym.outputs import temporary_path
from auv_gym.rerun_log._base import PARTIAL_SUFFIX, RERUN_VERSION, final_name

if TYPE_CHECKING:
    pass

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# The rerun CLI, verification, recovery of killed recordings
# ---------------------------------------------------------------------------------------
def rerun_executable() -> Path:
    """The ``rerun`` binary that ships with the installed rerun-sdk (``RERUN_CLI_PATH`` wins)."""
    env = os.environ.get("RERUN_CLI_PATH")
    if env:
        return Path(env)
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise RuntimeError(
            f"the rerun CLI is not installed (pip install rerun-sdk=={RERUN_VERSION})")
    exe = Path(spec.origin).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.exists():
        raise RuntimeError(f"the rerun CLI binary is missing at {exe}")
    return exe


def _run_cli(args: Sequence[str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(rerun_executable()), *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def verify(path: str | os.PathLike[str], *, check_footers: bool = True) -> tuple[bool, str]:
    """Run ``rerun rrd verify`` on ``path``. Returns ``(ok, output)``.

    ``check_footers=False`` accepts a file without the footer that :meth:`Recording.close`
    writes (a ``.partial`` left by a killed writer, before :func:`recover`).
    """
    args = ["rrd", "verify", str(path)]
    if not check_footers:
        args[2:2] = ["--check-footers", "false"]
    res = _run_cli(args)
    return res.returncode == 0, (res.stdout + res.stderr).strip()


_RRD_MAGIC = b"RRF2"
_RRD_STREAM_HEADER = 12  # magic (4) + version (4) + encoding options (4)
_RRD_FRAME_HEADER = 16  # message kind (u64 LE) + payload length (u64 LE)
_RRD_END = 0


def whole_frames_length(path: str | os.PathLike[str]) -> tuple[int, bool]:
    """Length of the longest prefix of ``path`` made of whole messages, and whether it ends.

    An ``.rrd`` stream (0.41) is a 12-byte header (``RRF2``, version, options) followed by
    messages, each a 16-byte header (kind, payload length; little-endian u64) and its
    payload; a finished file ends with an ``End`` message (kind 0) and a footer. A writer
    killed mid-message leaves a torn last message, which Rerun's reader rejects as a whole.

    Returns:
        ``(n_bytes, finished)``: ``finished`` is True when the ``End`` message was reached.

    Raises:
        ValueError: ``path`` is not an RRD stream.
    """
    data = Path(path).read_bytes()
    if len(data) < _RRD_STREAM_HEADER or data[:4] != _RRD_MAGIC:
        raise ValueError(f"path: {path} is not a Rerun .rrd stream (no {_RRD_MAGIC!r} header)")
    off = _RRD_STREAM_HEADER
    while off + _RRD_FRAME_HEADER <= len(data):
        kind, length = struct.unpack_from("<QQ", data, off)
        end = off + _RRD_FRAME_HEADER + length
        if end > len(data):
            break
        if kind == _RRD_END:
            return len(data), True
        off = end
    return off, False


def recover(path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None) -> Path:
    """Turn what a killed writer left (:func:`partial_files`) into a clean, verified ``.rrd``.

    Keeps the longest prefix of whole messages (everything flushed before the kill), then
    lets ``rerun rrd optimize`` rewrite it with a footer. The result passes
    ``rerun rrd verify``. A finished file is copied the same way.

    Args:
        path: The partial (or any) recording.
        out: Destination (default: ``<name>.recovered.rrd`` beside ``path``).

    Returns:
        The path of the recovered recording.
    """
    src = Path(path)
    if not src.is_file():
        raise ValueError(f"path: no such file: {src}")
    if out is None:
        stem = final_name(src).removesuffix(".rrd")
        out = src.with_name(f"{stem}.recovered.rrd")
    dst = Path(out)
    n, _ = whole_frames_length(src)
    dst.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(suffix=".rrd", dir=dst.parent)
    tmp_out = temporary_path(dst, PARTIAL_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as f, src.open("rb") as g:
            f.write(g.read(n))
        res = _run_cli(["rrd", "optimize", tmp_name, "-o", str(tmp_out)])
        if res.returncode != 0:
            raise RuntimeError(f"rerun rrd optimize failed on the prefix of {src}: "
                               f"{(res.stdout + res.stderr).strip()[-500:]}")
        os.replace(tmp_out, dst)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_out)
    return dst
