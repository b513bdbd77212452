"""Screenshots of the real Rerun web viewer on quadmj recordings.

Run ``python docs/make_screenshots.py`` (defaults: the README's pictures in ``docs/img/``).

For each recording (a scenario run here, or a given ``.rrd``):

1. serve it with the web viewer that ships with rerun-sdk
   (``rerun --web-viewer --bind 127.0.0.1 --web-viewer-port P --port Q FILE.rrd``, free ports);
2. open ``http://127.0.0.1:P/?url=rerun+http://127.0.0.1:Q/proxy&renderer=webgl`` in a headless
   Chromium driven by Playwright (software rendering through SwiftShader: WebGPU crashes there,
   hence ``renderer=webgl``);
3. wait until the data is drawn (30-40 s on two cores), save the default view;
4. for every requested tab: send the recording's own blueprint (``build_blueprint``) with that tab
   active to the viewer over gRPC, wait until the picture has changed and settled, save it.

The viewer draws everything (tab titles included) with egui into one ``<canvas>``: there is no DOM
text to click on. Tabs are therefore found by their *title in the blueprint* (case-insensitive
prefix, e.g. ``--tab att`` for "Attitude") and activated through the blueprint, exactly the state a
click would produce.

It fails loudly (one line on stderr, exit status 1) when the viewer reports an error (a page error,
a console error other than the viewer's blocked requests to the internet, the page's error
overlay, an ERROR from the server), when the server dies, or when the canvas stays blank (no
coloured pixels: no plotted data) within ``--timeout``. Server and browser are stopped on every exit
path (including SIGTERM and Ctrl-C). Exit status 2: bad arguments.

Needs Chromium (Debian: ``apt-get install chromium``) and Playwright's Python package
(``pip install -e ".[screenshots]"``); do not run ``playwright install``: the script uses the
system Chromium through ``executable_path``.

Examples::

    python docs/make_screenshots.py                            # docs/img/viewer_*.png (README)
    python docs/make_screenshots.py --scenario roll_0p2 --tab rotors --duration 2 --out /tmp/s
    python docs/make_screenshots.py --rrd runs/circle.rrd --tab position --tab attitude
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "docs" / "img"
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]
# The README's pictures: the paper scenario and the roll recovery, default view and two tabs each,
# and the onboard estimator converging from a misaligned start.
DEFAULT_SHOTS = {
    "hover_yaw": ["filter", "attitude", "rotors"],
    "roll_0p2": ["attitude", "limits"],
    "misalignment": ["estimator"],
}

# The viewer tries to reach the internet (fonts, version check): on an offline machine those
# requests fail with these console errors. They say nothing about the recording.
_OFFLINE_NOISE = re.compile(r"ERR_NAME_NOT_RESOLVED|ERR_INTERNET_DISCONNECTED|Failed to fetch")


class ScreenshotError(RuntimeError):
    """Something a user must hear about in one line."""


# ------------------------------------------------------------------------------------------------
# Picture checks (pure, on RGB arrays)
# ------------------------------------------------------------------------------------------------


def coloured_fraction(rgb: np.ndarray) -> float:
    """Fraction of pixels that are clearly coloured (max - min channel > 80).

    The viewer's chrome is grey; plotted series, the vehicle and the paths are coloured. Before
    the data arrive the fraction is ~0 (only the small orange "Software rasterizer" badge).
    """
    a = rgb.astype(np.int16)
    chroma = a.max(axis=-1) - a.min(axis=-1)
    return float(np.mean(chroma > 80))


def is_blank(rgb: np.ndarray) -> bool:
    """A canvas with (almost) no structure: luminance standard deviation below 2 grey levels."""
    return float(rgb.astype(np.float64).mean(axis=-1).std()) < 2.0


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ by more than a few grey levels between two frames."""
    if a.shape != b.shape:
        return 1.0
    return float(np.mean(np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1) > 8))


# ------------------------------------------------------------------------------------------------
# Processes
# ------------------------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_port(port: int, proc: subprocess.Popen[bytes], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ScreenshotError(f"the rerun server exited with status {proc.returncode}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise ScreenshotError(f"the rerun server did not listen on port {port} within {timeout:.0f} s")


@dataclass
class Server:
    """``rerun --web-viewer`` serving one file; its log is scanned for errors."""

    rrd: Path
    web_port: int = field(default_factory=free_port)
    grpc_port: int = field(default_factory=free_port)
    proc: subprocess.Popen[bytes] | None = None
    lines: list[str] = field(default_factory=list)

    def start(self) -> None:
        rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which(
            "rerun"
        )
        if rerun is None:
            raise ScreenshotError("the `rerun` executable (rerun-sdk) is not on PATH")
        cmd = [
            rerun,
            "--web-viewer",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            str(self.web_port),
            "--port",
            str(self.grpc_port),
            str(self.rrd),
        ]
        env = {**os.environ, "BROWSER": "true", "RERUN_TELEMETRY_ENABLED": "false"}
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
        threading.Thread(target=self._drain, daemon=True).start()
        wait_for_port(self.web_port, self.proc, 30.0)
        wait_for_port(self.grpc_port, self.proc, 30.0)

    def _drain(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for raw in self.proc.stdout:
            self.lines.append(re.sub(r"\x1b\[[0-9;]*m", "", raw.decode(errors="replace")).rstrip())

    def check(self) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            raise ScreenshotError(f"the rerun server exited with status {self.proc.returncode}")
        for line in self.lines:
            # the gRPC client of our own blueprint sender logs into this process, not the server
            if " ERROR " in line:
                raise ScreenshotError(f"rerun server: {line.split(' ERROR ', 1)[1].strip()}")

    @property
    def url(self) -> str:
        proxy = f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"
        query = urllib.parse.urlencode({"url": proxy, "renderer": "webgl"})
        return f"http://127.0.0.1:{self.web_port}/?{query}"

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)


@contextlib.contextmanager
def serving(rrd: Path) -> Iterator[Server]:
    server = Server(rrd)
    try:
        server.start()
        yield server
    finally:
        server.stop()


@contextlib.contextmanager
def terminate_cleanly() -> Iterator[None]:
    """SIGTERM/SIGHUP raise SystemExit, so that every ``finally`` (server, browser) runs."""

    def handler(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


# ------------------------------------------------------------------------------------------------
# Blueprints: which tab is shown
# ------------------------------------------------------------------------------------------------


def tab_titles(blueprint: Any) -> list[str]:
    tabs = _tabs_container(blueprint)
    return [] if tabs is None else [str(c.name) for c in tabs.contents]


def _tabs_container(blueprint: Any) -> Any:
    import rerun.blueprint as rrb

    stack = [blueprint.root_container]
    while stack:
        node = stack.pop()
        if isinstance(node, rrb.Tabs):
            return node
        stack.extend(getattr(node, "contents", []) or [])
    return None


def match_tab(titles: Sequence[str], wanted: str) -> str:
    """The tab title that ``wanted`` names: exact, else the one case-insensitive prefix match."""
    if wanted in titles:
        return wanted
    hits = [t for t in titles if t.lower().startswith(wanted.lower())]
    if len(hits) != 1:
        raise ScreenshotError(
            f"tab {wanted!r} {'is ambiguous' if hits else 'not found'}; tabs: {', '.join(titles)}"
        )
    return hits[0]


def active_tab_title(blueprint: Any) -> str | None:
    tabs = _tabs_container(blueprint)
    if tabs is None or not tabs.contents:
        return None
    i = tabs.active_tab
    if isinstance(i, str):
        return i
    return str(tabs.contents[i or 0].name)


def with_active_tab(blueprint: Any, title: str) -> Any:
    tabs = _tabs_container(blueprint)
    # by index: rerun resolves a tab *name* only for views, not for containers of views
    tabs.active_tab = [str(c.name) for c in tabs.contents].index(title)
    return blueprint


# ------------------------------------------------------------------------------------------------
# The browser
# ------------------------------------------------------------------------------------------------


@dataclass
class Viewer:
    """A headless Chromium page on the web viewer, collecting what it reports."""

    page: Any
    errors: list[str] = field(default_factory=list)
    offline: list[str] = field(default_factory=list)

    def attach(self) -> None:
        self.page.on("console", self._console)
        self.page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))
        self.page.on("crash", lambda _page: self.errors.append("the page crashed"))
        self.page.on("requestfailed", self._request_failed)

    def _console(self, msg: Any) -> None:
        if msg.type != "error":
            return
        text = " ".join(msg.text.split())
        (self.offline if _OFFLINE_NOISE.search(text) else self.errors).append(text)

    def _request_failed(self, request: Any) -> None:
        host = urllib.parse.urlparse(request.url).hostname
        if host in ("127.0.0.1", "localhost"):
            self.errors.append(f"request to the local server failed: {request.url}")

    def check(self) -> None:
        if self.errors:
            raise ScreenshotError(f"viewer error: {self.errors[0][:300]}")
        overlay = self.page.evaluate(
            """() => { const e = document.getElementById('center_text');
                       return e && e.classList.contains('visible') ? e.innerText : null; }"""
        )
        # The same element shows the loading progress ("Loading Application Bundle... 100%")
        # before it shows an error: on a busy machine it can still be up here.
        if overlay and not overlay.lstrip().startswith("Loading"):
            raise ScreenshotError(f"viewer error overlay: {' '.join(overlay.split())[:300]}")

    def frame(self) -> tuple[bytes, np.ndarray]:
        from PIL import Image

        png = self.page.screenshot()
        return png, np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def wait_until_drawn(
    viewer: Viewer,
    server: Server,
    timeout: float,
    *,
    previous: np.ndarray | None = None,
    what: str,
) -> tuple[bytes, np.ndarray]:
    """Poll screenshots until the picture shows data and has settled.

    Shows data: coloured pixels (> 0.5 %). Settled: two frames 1.5 s apart differ in < 0.2 % of
    the pixels. With ``previous``, the picture must also have changed from it (a new tab).
    """
    deadline = time.monotonic() + timeout
    last: np.ndarray | None = None
    png, rgb = viewer.frame()
    while True:
        viewer.check()
        server.check()
        drawn = not is_blank(rgb) and coloured_fraction(rgb) > 0.005
        moved = previous is None or changed_fraction(previous, rgb) > 0.01
        if drawn and moved and last is not None and changed_fraction(last, rgb) < 0.002:
            return png, rgb
        if time.monotonic() > deadline:
            state = "blank" if is_blank(rgb) else "without data" if not drawn else "unchanged"
            raise ScreenshotError(f"{what}: the canvas stayed {state} for {timeout:.0f} s")
        last = rgb
        time.sleep(1.5)
        png, rgb = viewer.frame()


def save_png(png: bytes, path: Path) -> int:
    """Save a screenshot as a small PNG: a 256-colour palette when that keeps every colour.

    The viewer's pictures have few colours, so a palette (octree) usually costs nothing; a
    median-cut palette would merge the rare series colours (green lines turn grey). When any
    colour moves by more than 40 levels, the full RGB picture is kept (optimised).
    """
    from PIL import Image

    rgb = Image.open(io.BytesIO(png)).convert("RGB")
    pal = rgb.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    moved = np.abs(
        np.asarray(pal.convert("RGB"), dtype=np.int16) - np.asarray(rgb, dtype=np.int16)
    ).max(axis=-1)
    img = pal if int(np.count_nonzero(moved > 40)) == 0 else rgb
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path, optimize=True)
    return path.stat().st_size


# ------------------------------------------------------------------------------------------------
# Recordings
# ------------------------------------------------------------------------------------------------


def record_scenario(name: str, out: Path, duration: float | None) -> Path:
    """Run ``scenarios/<name>.yaml`` with the CLI (as a user would) and return its ``.rrd``."""
    is_path = name.endswith((".yaml", ".yml"))
    scenario = Path(name) if is_path else REPO / "scenarios" / f"{name}.yaml"
    if not scenario.is_file():
        raise ScreenshotError(f"{scenario}: no such scenario")
    cmd = [sys.executable, "-m", "quadmj.run", str(scenario), "--out", str(out)]
    if duration is not None:
        cmd += ["--set", f"duration={duration:g}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, check=False)
    rrd = out / f"{scenario.stem}.rrd"
    # 1 = thresholds failed (a short --duration often does): the recording is still written.
    if proc.returncode not in (0, 1) or not rrd.is_file():
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise ScreenshotError(f"quadmj.run {scenario.name} failed ({proc.returncode}): {last}")
    return rrd


def recording_blueprint(rrd: Path) -> tuple[Any, str, str]:
    """The blueprint the file was written with (rebuilt from its data), and its store ids."""
    from rerun.chunk import RrdReader

    from quadmj.recording import read_recording
    from quadmj.recording.blueprint import blueprint_for_episode

    try:
        episode = read_recording(rrd)  # one-line ValueError for foreign or corrupt files
        stores = RrdReader(rrd).recordings()
    except (OSError, ValueError, RuntimeError) as exc:
        raise ScreenshotError(str(exc).splitlines()[0]) from exc
    return blueprint_for_episode(episode), stores[0].application_id, stores[0].recording_id


def shoot(
    rrd: Path,
    tabs: Sequence[str],
    out: Path,
    stem: str,
    *,
    chromium: str,
    size: tuple[int, int],
    timeout: float,
    log: Any,
) -> list[Path]:
    """Screenshots of one recording: ``<stem>.png`` (default view), ``<stem>_<tab>.png``."""
    import rerun as rr
    from playwright.sync_api import sync_playwright

    blueprint, app_id, rec_id = recording_blueprint(rrd)
    titles = tab_titles(blueprint)
    chosen = [match_tab(titles, t) for t in tabs]
    saved: list[Path] = []
    t0 = time.monotonic()
    with serving(rrd) as server, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            viewer = Viewer(page)
            viewer.attach()
            page.goto(server.url, wait_until="load", timeout=60_000)
            png, rgb = wait_until_drawn(viewer, server, timeout, what=f"{rrd.name} default view")
            path = out / f"{stem}.png"
            kb = save_png(png, path) / 1024
            log(f"{path}: {kb:.0f} KB after {time.monotonic() - t0:.0f} s")
            saved.append(path)
            if chosen:
                # Same application and recording id as the file: the viewer applies the blueprint
                # to the open recording instead of opening a new, empty one.
                rec = rr.RecordingStream(app_id, recording_id=rec_id)
                rec.connect_grpc(f"rerun+http://127.0.0.1:{server.grpc_port}/proxy")
                try:
                    shown = active_tab_title(blueprint)
                    for title in chosen:
                        if title != shown:  # the tab on screen already: nothing to wait for
                            rec.send_blueprint(
                                with_active_tab(blueprint, title), make_default=False
                            )
                            rec.flush()
                            png, rgb = wait_until_drawn(
                                viewer,
                                server,
                                timeout,
                                previous=rgb,
                                what=f"{rrd.name} tab {title}",
                            )
                            shown = title
                        slug = re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_")
                        path = out / f"{stem}_{slug}.png"
                        kb = save_png(png, path) / 1024
                        log(f"{path}: {kb:.0f} KB after {time.monotonic() - t0:.0f} s")
                        saved.append(path)
                finally:
                    rec.disconnect()
            viewer.check()
            server.check()
        finally:
            browser.close()
    return saved


# ------------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------------


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="make_screenshots.py",
        description="Screenshots of the Rerun web viewer on quadmj recordings (headless Chromium).",
    )
    p.add_argument(
        "--scenario",
        action="append",
        default=[],
        metavar="NAME",
        help="scenario to run and shoot (scenarios/NAME.yaml or a path); repeatable",
    )
    p.add_argument(
        "--rrd",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="an existing recording to shoot; repeatable",
    )
    p.add_argument(
        "--tab",
        action="append",
        default=None,
        metavar="TITLE",
        help="tab to shoot besides the default view (title prefix); repeatable",
    )
    p.add_argument("--duration", type=float, default=None, help="scenario duration [s]")
    p.add_argument("--out", type=Path, default=OUT, help="output directory (docs/img)")
    p.add_argument("--prefix", default="viewer_", help="file name prefix (viewer_)")
    p.add_argument("--size", default="1600x1000", help="viewport WIDTHxHEIGHT (1600x1000)")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for a picture")
    p.add_argument("--chromium", default=None, help="Chromium binary (default: chromium on PATH)")
    args = p.parse_args(argv)
    m = re.fullmatch(r"(\d+)x(\d+)", args.size)
    if not m:
        p.error(f"--size: expected WIDTHxHEIGHT, got {args.size!r}")
    args.size = (int(m[1]), int(m[2]))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    chromium = args.chromium or shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print(
            "error: chromium not found (apt-get install chromium, or --chromium PATH)",
            file=sys.stderr,
        )
        return 2
    if not args.scenario and not args.rrd:
        jobs: list[tuple[str, list[str]]] = list(DEFAULT_SHOTS.items())
    else:
        tabs = args.tab if args.tab is not None else []
        jobs = [(s, tabs) for s in args.scenario] + [(str(r), tabs) for r in args.rrd]
    start = time.monotonic()
    try:
        with terminate_cleanly(), tempfile.TemporaryDirectory(prefix="quadmj-shots-") as tmp:
            for source, tabs in jobs:
                if source.endswith(".rrd"):
                    rrd = Path(source)
                    if not rrd.is_file():
                        raise ScreenshotError(f"{rrd}: no such file")
                else:
                    rrd = record_scenario(source, Path(tmp), args.duration)
                shoot(
                    rrd,
                    tabs,
                    args.out,
                    f"{args.prefix}{rrd.stem}",
                    chromium=chromium,
                    size=args.size,
                    timeout=args.timeout,
                    log=lambda s: print(s, flush=True),
                )
    except ScreenshotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except ImportError as exc:
        print(f"error: {exc.name or exc}: pip install -e '.[screenshots]'", file=sys.stderr)
        return 2
    print(f"done in {time.monotonic() - start:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
