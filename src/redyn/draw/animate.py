"""Animations of a run: the machine moving, a time stamp, the cylinder pressures as bars.

A run is a ``redyn simulate`` CSV (columns ``q_<coordinate> [rad]``, in either state
coordinates) or a measured run (``io.measurement``: cylinder lengths ``d_<cylinder>``,
turned into q by the inverse position of a fully actuated machine). Frames are taken at
``speed / fps`` s of run time from the first sample to the last (both included, the spacing
rounded so that they fit), the run linearly interpolated there: a 60 s run at 25 fps is
1501 frames, whatever its sample rate. The moving artists are blitted over a background
drawn once, so a frame costs a few milliseconds. GIF through Pillow; MP4 through ffmpeg.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redyn.draw.geometry import Geometry, frame_axes
from redyn.draw.machine import BODY_COLORS, MachineArtists
from redyn.errors import InputError, MeasurementError, OutputError, refuse_existing
from redyn.io.files import atomic_write, read_text
from redyn.io.reader import MAX_MAGNITUDE

DPI = 80            # pixels per inch of the frames (8 x 4.5 in: 640 x 360 px)
MAX_FPS = 120.0     # frames per second at most
SPEEDS = (1e-3, 1e3)  # run seconds per second of animation, least and most
MAX_FRAMES = 10_000   # frames of one animation (400 s at 25 fps; ~1 ms each to draw)


@dataclass(frozen=True)
class Run:
    """A run: times t (N,) s, and q (N, n) rad or cylinder lengths d (N, m) m; chamber
    pressures p_cap, p_rod (N, m) Pa or None; ``source`` the file."""

    t: np.ndarray
    q: np.ndarray | None
    d: np.ndarray | None
    p_cap: np.ndarray | None
    p_rod: np.ndarray | None
    source: str = ""

    def q_at(self, times, model) -> np.ndarray:
        """q (k, n) rad at times (k,) s, interpolated linearly (from d: through the inverse
        position of the model)."""
        if self.q is not None:
            return np.column_stack([np.interp(times, self.t, c) for c in self.q.T])
        d = np.column_stack([np.interp(times, self.t, c) for c in self.d.T])
        return np.array([model.from_actuator(di, np.zeros(model.n_act))[0] for di in d])

    def pressures_at(self, times) -> np.ndarray | None:
        """(k, m, 2) Pa: cap and rod pressure of every cylinder at times (k,) s, or None."""
        if self.p_cap is None:
            return None
        return np.stack([np.column_stack([np.interp(times, self.t, c) for c in p.T])
                         for p in (self.p_cap, self.p_rod)], axis=-1)


def read_run(path, model) -> Run:
    """A simulated run (q columns) or a measured run (d columns) of ``model``."""
    lines = [ln for ln in read_text(path, InputError, "run").splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    names = [c.split("[")[0].strip() for c in lines[0].split(",")] if lines else []
    qcols = [f"q_{c}" for c in model.coordinate_names]
    if "t" in names and all(c in names for c in qcols):
        try:
            data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
        except ValueError as exc:
            raise InputError(f"{path}: a row is not numbers ({exc})") from None
        if data.shape[0] < 1 or data.shape[1] != len(names):
            raise InputError(f"{path}: no rows, or rows of another length than the header")
        col = {k: data[:, names.index(k)] for k in names}
        acts = model.actuator_names
        has_p = all(f"p_{s}_{a}" in col for a in acts for s in ("cap", "rod"))
        _check_finite(path, lines, names, data, names)   # every cell, as read_measurement
        p = ([np.column_stack([col[f"p_{s}_{a}"] for a in acts]) for s in ("cap", "rod")]
             if has_p and acts else [None, None])
        run = Run(col["t"], np.column_stack([col[c] for c in qcols]), None, *p, str(path))
    else:
        from redyn.io.measurement import read_measurement
        try:
            m = read_measurement(path, actuators=model.actuator_names, min_samples=1)
        except MeasurementError as exc:
            raise InputError(f"{exc} (a run needs q_{{coordinate}} [rad] columns of "
                             f"'{model.name}' ({', '.join(qcols)}), or a measurement's "
                             "d columns)") from None
        if not model.fully_actuated:
            raise InputError(f"{path}: a measured run gives cylinder lengths only; "
                             f"'{model.name}' is not fully actuated, so q cannot follow")
        run = Run(m.t, None, m.d, m.p_cap, m.p_rod, str(path))
    if not np.all(np.diff(run.t) > 0):
        raise InputError(f"{path}: the times are not strictly increasing")
    return run


def _check_finite(path, lines, names, data, used) -> None:
    """Every cell of the columns ``used`` is a finite number within the magnitude any
    quantity of a machine can have (``io.reader.MAX_MAGNITUDE``, as model files)."""
    for name in used:
        j = names.index(name)
        bad = np.flatnonzero(~(np.abs(data[:, j]) <= MAX_MAGNITUDE))
        if bad.size:
            raise InputError(f"{path}, data row {bad[0] + 1}, column '{name}': "
                             f"{float(data[bad[0], j])!r} is not a finite number of at most "
                             f"{MAX_MAGNITUDE:g} in SI")


def frame_times(t, fps: float = 25.0, speed: float = 1.0) -> np.ndarray:
    """Frame times (k,) s over [t[0], t[-1]]: one per speed/fps s of run time, both ends
    in; fps in (0, MAX_FPS], speed in SPEEDS, at most MAX_FRAMES frames."""
    for name, v, lo, hi in (("--fps", fps, 0.0, MAX_FPS), ("--speed", speed, *SPEEDS)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (
                math.isfinite(v) and (lo < v <= hi if name == "--fps" else lo <= v <= hi)):
            span = f"(0, {hi:g}]" if name == "--fps" else f"[{lo:g}, {hi:g}]"
            raise InputError(f"{name} must be a number in {span}, got {v!r}")
    t0, t1 = float(t[0]), float(t[-1])
    frames = (t1 - t0) * fps / speed + 1          # a float: no overflow before the check
    if not frames <= MAX_FRAMES:
        raise InputError(f"{t1 - t0:.6g} s of run at {fps:g} fps and speed {speed:g} is "
                         f"{frames:.3g} frames, more than {MAX_FRAMES}: a lower --fps or a "
                         "higher --speed")
    return np.linspace(t0, t1, int(round(frames - 1)) + 1)


class Animator:
    """The figure of an animation and its frames (RGBA arrays, height x width x 4)."""

    def __init__(self, model, run: Run, fps: float = 25.0, speed: float = 1.0):
        import matplotlib.pyplot as plt

        self.model, self.fps, self.speed = model, fps, speed
        self.times = frame_times(run.t, fps, speed)
        self.q = run.q_at(self.times, model)                       # (k, n) rad
        self.p = run.pressures_at(self.times)                      # (k, m, 2) Pa or None
        self.geometry = Geometry.of_model(model)
        self.scenes = [self.geometry.scene(q) for q in self.q]
        ext = np.array([s.extent() for s in self.scenes])
        extent = np.vstack([ext[:, 0].min(axis=0), ext[:, 1].max(axis=0)])
        slewing = model.mechanism.slew is not None
        self.fig = plt.figure(figsize=(12 if slewing else 8, 4.5), dpi=DPI)
        if slewing:              # side view, plan view (draw/plan.py), pressures
            ax = self.fig.add_axes((0.05, 0.11, 0.40, 0.82))
            top = self.fig.add_axes((0.50, 0.11, 0.30, 0.82))
            bars = self.fig.add_axes((0.86, 0.11, 0.13, 0.82))
        else:
            ax = self.fig.add_axes((0.08, 0.11, 0.62, 0.82))
            bars = self.fig.add_axes((0.78, 0.11, 0.2, 0.82))
        frame_axes(ax, extent, pad=0.05)
        ax.set_title(model.mechanism.title or model.name, fontsize=9)
        self.machine = MachineArtists(ax, self.geometry, self.scenes[0], labels=False,
                                      animated=True)
        self.plan = None
        if slewing:
            from redyn.draw.plan import PlanArtists, PlanView, frame_plan
            view = PlanView(model.mechanism)
            frame_plan(top, view.extent(self.scenes[::max(1, len(self.scenes) // 50)]))
            self.plan = PlanArtists(top, view, self.scenes[0], BODY_COLORS, animated=True)
        self.stamp = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=8,
                             family="monospace", animated=True)
        self.bars = []
        names = model.actuator_names
        if self.p is not None and names:
            top = max(float(self.p.max()), getattr(model.mechanism.supply, "supply_pressure",
                                                   None) or 0.0) / 1e6 * 1.05
            x = np.arange(len(names))
            for j, (side, color) in enumerate((("cap", "C3"), ("rod", "C0"))):
                cont = bars.bar(x + (j - 0.5) * 0.38, np.zeros(len(names)), 0.36, color=color,
                                label=f"{side} side")
                for r in cont:
                    r.set_animated(True)
                self.bars.append(list(cont))
            bars.set_xticks(x, names, rotation=45, fontsize=7)
            bars.set_ylim(0, max(top, 1e-3))
            bars.legend(fontsize=7, loc="upper right")
        else:
            bars.text(0.5, 0.5, "no pressures\nin the run", ha="center", transform=bars.transAxes)
            bars.set_xticks([])
        bars.set_ylabel("pressure [MPa]")
        self._moving = (self.machine.artists() + (self.plan.artists() if self.plan else [])
                        + [self.stamp] + [r for b in self.bars for r in b])
        self._background = None

    def __len__(self) -> int:
        return len(self.times)

    def update(self, k: int) -> None:
        """Move every artist to frame k (the state at ``times[k]``)."""
        self.machine.update(self.scenes[k])
        if self.plan is not None:
            self.plan.update(self.scenes[k])
        self.stamp.set_text(f"t = {self.times[k] - self.times[0]:6.2f} s")
        for j, rects in enumerate(self.bars):
            for i, r in enumerate(rects):
                r.set_height(self.p[k, i, j] / 1e6)

    def frame(self, k: int) -> np.ndarray:
        """Frame k as an RGBA array, drawn by blitting over the static background."""
        canvas = self.fig.canvas
        if self._background is None:
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        self.update(k)
        for a in self._moving:
            if a.get_visible():
                a.axes.draw_artist(a)
        return np.asarray(canvas.buffer_rgba()).copy()

    def still(self, k: int) -> np.ndarray:
        """Frame k drawn in full, without blitting (the reference for the frames)."""
        self.update(k)
        for a in self._moving:
            a.set_animated(False)
        try:
            self.fig.canvas.draw()
            return np.asarray(self.fig.canvas.buffer_rgba()).copy()
        finally:
            for a in self._moving:
                a.set_animated(True)

    def close(self) -> None:
        import matplotlib.pyplot as plt
        plt.close(self.fig)


def _write_gif(anim: Animator, fh) -> None:
    from PIL import Image

    first, frames = None, []
    for k in range(len(anim)):
        im = Image.fromarray(anim.frame(k)[..., :3])
        if first is None:
            first = im.quantize(colors=128, method=Image.Quantize.FASTOCTREE)
            frames.append(first)
        else:
            frames.append(im.quantize(palette=first, dither=Image.Dither.NONE))
    frames[0].save(fh, format="GIF", save_all=True, append_images=frames[1:], loop=0,
                   duration=max(int(round(1000 / anim.fps)), 10), optimize=False)


def ffmpeg() -> str | None:
    """The ffmpeg executable on the PATH, or None."""
    return shutil.which("ffmpeg")


def _write_mp4(anim: Animator, fh, exe: str) -> None:
    h, w = anim.frame(0).shape[:2]
    cmd = [exe, "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{w}x{h}",
           "-r", f"{anim.fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-pix_fmt", "yuv420p", "-vcodec", "libx264", "-movflags", "frag_keyframe+empty_moov",
           "-f", "mp4", "pipe:1"]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=fh, stderr=subprocess.PIPE)
    try:
        for k in range(len(anim)):
            proc.stdin.write(anim.frame(k).tobytes())
        proc.stdin.close()
    except BrokenPipeError:
        pass
    if proc.wait() != 0:
        raise OutputError(f"ffmpeg failed: {proc.stderr.read().decode(errors='replace')[-300:]}")


def animate(model, run: Run, out, fps: float = 25.0, speed: float = 1.0,
            overwrite: bool = False) -> Path:
    """Write the animation of ``run`` to ``out`` (.gif, or .mp4 where ffmpeg exists)."""
    out = Path(out)
    kind = out.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise InputError(f"{out}: an animation is written as .gif or .mp4, not '{kind}'")
    refuse_existing([out], overwrite)            # before any rendering
    exe = ffmpeg() if kind == ".mp4" else None
    if kind == ".mp4" and exe is None:
        raise OutputError(f"{out}: writing MP4 needs ffmpeg on the PATH, and there is none "
                          "here; install ffmpeg or write a .gif")
    anim = Animator(model, run, fps, speed)
    try:
        with atomic_write(out, overwrite, mode="wb") as fh:
            _write_gif(anim, fh) if kind == ".gif" else _write_mp4(anim, fh, exe)
    finally:
        anim.close()
    return out
