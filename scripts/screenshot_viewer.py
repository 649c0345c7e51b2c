"""Screenshot recordings the way a user sees them: ``auv-gym view --web`` + headless Chromium.

Serves each FILE with ``auv-gym view --web`` (on 127.0.0.1, free ports), opens the address
it prints in headless Chromium (software WebGL: Rerun's web viewer then says "Software
rasterizer"), waits in real time for the viewer to load and stream the recording (the
``--virtual-time-budget`` of a plain ``chromium --screenshot`` does not wait for the
WebAssembly viewer), and saves a PNG, downscaled and palette-quantized to stay small.

Needs ``chromium`` (Debian: ``apt-get install -y chromium``) and the Chrome DevTools
protocol client ``websocket-client`` (``pip install websocket-client==1.9.2``; not a
project dependency). Under load, raise ``--wait``.

    PYTHONPATH=$PWD .venv/bin/python scripts/screenshot_viewer.py --out docs/screenshots \\
        runs/sim.rrd runs/lqr.rrd [--wait 60] [--size 1600,1000] [--scale 0.75]
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def shoot(rrd: Path, out: Path, wait: float, size: tuple[int, int], scale: float) -> None:
    import websocket
    from PIL import Image

    web, grpc, cdp = free_port(), free_port(), free_port()
    server = subprocess.Popen([sys.executable, "-m", "auv_gym.cli", "view", "--web", "--port",
                               str(web), "--grpc-port", str(grpc), str(rrd)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    line = server.stderr.readline()  # "view: serving … open <address> (Ctrl-C stops)"
    url = line.split(" open ", 1)[1].split(" ", 1)[0]
    # keep reading the server's log, or a full pipe would stall it
    threading.Thread(target=server.stderr.read, daemon=True).start()
    profile = tempfile.mkdtemp()
    browser = subprocess.Popen(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--use-angle=swiftshader", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
         f"--remote-debugging-port={cdp}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        for _ in range(120):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{cdp}/json") as r:
                    page = next(t for t in json.load(r) if t["type"] == "page")
                break
            except (OSError, StopIteration):
                time.sleep(0.5)
        ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=120)
        ids = iter(range(1, 10**6))

        def call(method: str, **params: object) -> dict:
            i = next(ids)
            ws.send(json.dumps({"id": i, "method": method, "params": params}))
            while True:
                msg = json.loads(ws.recv())
                if msg.get("id") == i:
                    return msg.get("result", {})

        call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1],
             deviceScaleFactor=1, mobile=False)
        call("Page.navigate", url=url)
        time.sleep(wait)
        png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
        img = Image.open(io.BytesIO(png)).convert("RGB")
        if scale != 1.0:
            img = img.resize((round(img.width * scale), round(img.height * scale)),
                             Image.Resampling.LANCZOS)
        out.parent.mkdir(parents=True, exist_ok=True)
        img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
        print(f"{rrd} -> {out} ({out.stat().st_size // 1024} KiB) via {url}")
    finally:
        os.killpg(browser.pid, signal.SIGTERM)
        browser.wait()
        server.send_signal(signal.SIGTERM)  # `view --web` stops its server and ends
        try:
            server.wait(timeout=60)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        shutil.rmtree(profile, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path, metavar="FILE.rrd")
    ap.add_argument("--out", type=Path, default=Path("screenshots"), help="output folder")
    ap.add_argument("--wait", type=float, default=60.0, help="seconds to let the viewer load")
    ap.add_argument("--size", default="1600,1000", help="window size WIDTH,HEIGHT")
    ap.add_argument("--scale", type=float, default=0.75, help="downscale of the saved PNG")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split(","))
    for f in args.files:
        shoot(f, args.out / f"{f.stem}.png", args.wait, (w, h), args.scale)


if __name__ == "__main__":
    main()
