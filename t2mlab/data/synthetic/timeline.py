"""The motion timeline: primitives write channels into it, blending turns them into one pose track.

A synthetic motion is a sequence of action primitives (``primitives.py``).  Each primitive
adds, over its own stretch of frames and weighted by a smooth envelope, contributions to a
small set of channels: the root's body-frame velocity and yaw rate (integrated into a
path), a root height offset, pelvis and joint Euler angles, arm swing, and *foot swings*
(the times a foot leaves the floor and where it lands).  Because every contribution is a
C1-smooth curve that fades in and out, overlapping the end of one action with the start of
the next blends them without pops (joint velocities stay continuous).

Feet are solved last (``Timeline.build``): a foot is planted at a fixed world spot between
swings -- that is what keeps stance feet from sliding -- and a swing moves it on a smooth
arc to a landing spot chosen from the root path at mid-stance (how a walker places feet
under the hips).  The root height is then capped so both legs reach their targets
(``body.max_root_height``), which lowers the pelvis in long strides, lunges and squats.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from t2mlab.data.synthetic import body
from t2mlab.data.synthetic.style import MotionStyle

FPS = 20.0
GRAVITY = 9.81


def smoothstep(u: np.ndarray) -> np.ndarray:
    """Quintic ease 0 -> 1 on u in [0, 1] with zero first and second derivative at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6 * u - 15) + 10)


def envelope(n: int, ramp_in: float, ramp_out: float) -> np.ndarray:
    """Weight curve of an action over n frames: eases in over ``ramp_in`` frames, out over ``ramp_out``.

    Shapes: -> (n,)
    """
    t = np.arange(n, dtype=np.float64)
    w = np.ones(n)
    if ramp_in > 0:
        w = w * smoothstep((t + 0.5) / ramp_in)
    if ramp_out > 0:
        w = w * smoothstep((n - 0.5 - t) / ramp_out)
    return w


def bump(u: np.ndarray) -> np.ndarray:
    """0 at u=0 and u=1, 1 at u=0.5, zero slope at the ends: 16 u^2 (1-u)^2."""
    u = np.clip(u, 0.0, 1.0)
    return 16.0 * u * u * (1 - u) * (1 - u)


@dataclass
class Swing:
    """One flight of a foot between two plantings (times in fractional frames).

    place:     "path" lands under the hip at the root path's position at ``ref``;
               "stay" lands where the foot took off.
    offset:    (lateral toward the body's left, forward) extra landing offset in metres,
               in the heading frame at ``ref`` (a lunge steps 0.6 m forward).
    clearance: peak toe height of the arc in metres.
    lift:      optional extra toe height per frame of the swing (jumps follow the body up).
    rel:       optional (n, 3) body-frame toe offset per frame of the swing (kicks), zero at the ends.
    pitch:     optional (n,) extra toe-down pitch per frame of the swing.
    land_pitch: extra pitch the foot keeps after landing (a kneeling foot's tucked toes).
    heel_off:  frames of heel raise before take-off (walking); 0 for none.
    """

    t0: float
    t1: float
    place: str = "path"
    ref: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)
    clearance: float = 0.1
    lift: np.ndarray | None = None
    rel: np.ndarray | None = None
    pitch: np.ndarray | None = None
    land_pitch: float = 0.0
    heel_off: float = 0.0


@dataclass
class Timeline:
    """Channels of one motion under construction (T frames at 20 fps)."""

    T: int
    style: MotionStyle
    vel: np.ndarray = field(init=False)  # (T, 2) body-frame velocity (left, forward), m/s
    yaw_rate: np.ndarray = field(init=False)  # (T,) rad/s, + = turning left
    root_dy: np.ndarray = field(init=False)  # (T,) height offset from standing, m
    root_shift: np.ndarray = field(init=False)  # (T, 2) body-frame (left, forward) offset, m
    pelvis: np.ndarray = field(init=False)  # (T, 3) pelvis Euler angles
    angles: np.ndarray = field(init=False)  # (T, J, 3) joint Euler angles (actions)
    swing_angles: np.ndarray = field(init=False)  # (T, J, 3) locomotion arm swing
    arm_busy: np.ndarray = field(init=False)  # (T, 2) 1 where an action owns the left/right arm
    swings: list[list[Swing]] = field(init=False)
    stance: np.ndarray = field(init=False)  # (2, T) True while a foot is planted (filled by build)

    def __post_init__(self):
        T = self.T
        self.vel = np.zeros((T, 2))
        self.yaw_rate = np.zeros(T)
        self.root_dy = np.zeros(T)
        self.root_shift = np.zeros((T, 2))
        self.pelvis = np.zeros((T, 3))
        self.angles = np.zeros((T, 22, 3))
        self.swing_angles = np.zeros((T, 22, 3))
        self.arm_busy = np.zeros((T, 2))
        self.swings = [[], []]
        self.stance = np.ones((2, self.T), dtype=bool)

    # -- writing helpers -------------------------------------------------------------------
    def span(self, start: int, n: int) -> slice:
        """Frames [start, start+n) clipped to the clip."""
        return slice(max(0, start), min(self.T, start + n))

    def add(self, arr: np.ndarray, start: int, values: np.ndarray) -> None:
        """Add ``values`` (n, ...) into ``arr`` from frame ``start`` (clipped to the clip)."""
        n = values.shape[0]
        sl = self.span(start, n)
        arr[sl] += values[sl.start - start : sl.stop - start]

    def add_swing(self, side: int, swing: Swing) -> None:
        """Schedule a foot swing; a swing that would start before the foot has landed is delayed."""
        previous = self.swings[side][-1] if self.swings[side] else None
        if previous is not None and swing.t0 < previous.t1 + 2:
            shift = previous.t1 + 2 - swing.t0
            swing.t0 += shift
            swing.t1 += shift
            swing.ref += shift
        self.swings[side].append(swing)

    # -- solving ---------------------------------------------------------------------------
    def root_path(self) -> tuple[np.ndarray, np.ndarray]:
        """Heading and ground-plane root path from the integrated yaw rate and velocity.

        Shapes: -> heading (T,), xz (T, 2) as world (x, z)
        """
        heading = self.style.heading0 + np.concatenate([[0.0], np.cumsum(self.yaw_rate[:-1])]) / FPS
        left = np.stack([np.cos(heading), -np.sin(heading)], -1)  # (T, 2) world (x, z) of the body's left
        fwd = np.stack([np.sin(heading), np.cos(heading)], -1)  # (T, 2)
        step = (left * self.vel[:, :1] + fwd * self.vel[:, 1:]) / FPS
        xz = np.concatenate([np.zeros((1, 2)), np.cumsum(step[:-1], axis=0)])
        return heading, xz

    def _interp(self, arr: np.ndarray, t: float) -> np.ndarray:
        t = float(np.clip(t, 0, self.T - 1))
        i = int(np.floor(t))
        j = min(i + 1, self.T - 1)
        a = t - i
        return arr[i] * (1 - a) + arr[j] * a

    def _spot(self, side: int, heading: np.ndarray, xz: np.ndarray, t: float, offset=(0.0, 0.0)):
        """Toe landing spot and foot yaw under the hip at time ``t`` on the root path."""
        st = self.style
        sign = 1.0 if side == body.LEFT else -1.0
        h = float(self._interp(heading, t))
        p = self._interp(xz, t)
        lat = sign * st.stance_width + offset[0]
        fwd = st.toe_forward + offset[1]
        x = p[0] + lat * np.cos(h) + fwd * np.sin(h)
        z = p[1] - lat * np.sin(h) + fwd * np.cos(h)
        return np.array([x, 0.0, z]), h + sign * st.toe_out

    def _feet(self, heading: np.ndarray, xz: np.ndarray):
        """Toe positions, foot pitch and yaw of both feet over the clip.  Shapes: (2,T,3), (2,T), (2,T)"""
        T = self.T
        st = self.style
        toe = np.zeros((2, T, 3))
        pitch = np.full((2, T), st.foot_pitch)
        yaw = np.zeros((2, T))
        t_idx = np.arange(T, dtype=np.float64)
        for side in (body.LEFT, body.RIGHT):
            pos, fyaw = self._spot(side, heading, xz, 0.0)
            extra_pitch = 0.0
            cursor = 0
            for sw in sorted(self.swings[side], key=lambda s: s.t0):
                i0 = int(np.clip(np.ceil(sw.t0), 0, T))
                i1 = int(np.clip(np.floor(sw.t1), 0, T - 1))
                if sw.place == "path":
                    land, land_yaw = self._spot(side, heading, xz, sw.ref, sw.offset)
                else:
                    land, land_yaw = pos.copy(), fyaw
                # planted until take-off
                toe[side, cursor:i0] = pos
                yaw[side, cursor:i0] = fyaw
                pitch[side, cursor:i0] += extra_pitch
                self.stance[side, cursor:i0] = True
                if sw.heel_off > 0:  # heel rises about the planted toe before take-off
                    h0 = max(0, int(np.floor(sw.t0 - sw.heel_off)))
                    u = (t_idx[h0:i0] - (sw.t0 - sw.heel_off)) / sw.heel_off
                    pitch[side, h0:i0] += st.heel_raise * smoothstep(u)
                if i1 >= i0:
                    u = (t_idx[i0 : i1 + 1] - sw.t0) / max(sw.t1 - sw.t0, 1e-6)
                    s = smoothstep(u)[:, None]
                    seg = pos * (1 - s) + land * s
                    seg[:, 1] = sw.clearance * bump(u)
                    if sw.lift is not None:
                        seg[:, 1] += _resample(sw.lift, len(u), sw, t_idx[i0 : i1 + 1])
                    yaw_seg = fyaw * (1 - s[:, 0]) + land_yaw * s[:, 0]
                    if sw.rel is not None:
                        rel = _resample(sw.rel, len(u), sw, t_idx[i0 : i1 + 1])  # (n, 3) body frame
                        hh = heading[i0 : i1 + 1]
                        seg[:, 0] += rel[:, 0] * np.cos(hh) + rel[:, 2] * np.sin(hh)
                        seg[:, 1] += rel[:, 1]
                        seg[:, 2] += -rel[:, 0] * np.sin(hh) + rel[:, 2] * np.cos(hh)
                    toe[side, i0 : i1 + 1] = seg
                    yaw[side, i0 : i1 + 1] = yaw_seg
                    p_swing = extra_pitch * (1 - s[:, 0]) + sw.land_pitch * s[:, 0]
                    if sw.heel_off > 0:  # the raised heel comes back down early in the swing
                        p_swing = p_swing + st.heel_raise * (1 - smoothstep(u / 0.6))
                    if sw.pitch is not None:
                        p_swing = p_swing + _resample(sw.pitch, len(u), sw, t_idx[i0 : i1 + 1])
                    pitch[side, i0 : i1 + 1] += p_swing
                    self.stance[side, i0 : i1 + 1] = False
                pos, fyaw, extra_pitch = land, land_yaw, sw.land_pitch
                cursor = i1 + 1
            toe[side, cursor:] = pos
            yaw[side, cursor:] = fyaw
            pitch[side, cursor:] += extra_pitch
            self.stance[side, cursor:] = True
        return toe, pitch, yaw

    def build(self) -> body.PoseTracks:
        """Blend every channel into one pose track (feet planted, legs reaching)."""
        st = self.style
        T = self.T
        heading, xz = self.root_path()
        toe, pitch, yaw = self._feet(heading, xz)

        angles = st.posture_angles()[None] + self.angles  # (T, J, 3)
        free = 1.0 - np.clip(self.arm_busy, 0.0, 1.0)  # (T, 2)
        for side, joints in ((0, (13, 16, 18)), (1, (14, 17, 19))):
            angles[:, list(joints)] += self.swing_angles[:, list(joints)] * free[:, side, None, None]
        pelvis = st.pelvis_angles()[None] + self.pelvis

        shift = self.root_shift
        root = np.zeros((T, 3))
        root[:, 0] = xz[:, 0] + shift[:, 0] * np.cos(heading) + shift[:, 1] * np.sin(heading)
        root[:, 2] = xz[:, 1] - shift[:, 0] * np.sin(heading) + shift[:, 1] * np.cos(heading)
        root[:, 1] = st.stand_height + self.root_dy
        tracks = body.PoseTracks(root=root, heading=heading, pelvis=pelvis, angles=angles,
                                 toe=toe, foot_pitch=pitch, foot_yaw=yaw)
        # Lower the pelvis wherever a PLANTED leg could not reach (smoothly, never less than needed).
        pelvis_q = body.pelvis_rotation(tracks)
        caps = body.max_root_height(tracks, pelvis_q)  # (2, T)
        need = np.maximum(root[None, :, 1] - caps, 0.0) * self.stance  # (2, T)
        need = need.max(0)
        if need.max() > 0:
            root[:, 1] -= _smooth_cover(need, radius=4)
        # A swinging foot that would over-stretch its leg rises instead (the heel kicks up).
        for side in (body.LEFT, body.RIGHT):
            lift = body.swing_lift(tracks, pelvis_q, side) * ~self.stance[side]
            if lift.max() > 0:
                toe[side, :, 1] += _smooth_cover(lift, radius=2) * ~self.stance[side]
        return tracks


def _smooth_cover(need: np.ndarray, radius: int) -> np.ndarray:
    """A smooth curve that is >= ``need`` everywhere (max filter, then a Gaussian no wider than it)."""
    padded = maximum_filter1d(need, size=2 * radius + 1, mode="nearest")
    smooth = gaussian_filter1d(padded, sigma=radius / 2.5, mode="nearest", truncate=2.5)
    return np.maximum(smooth, need)


def _resample(curve: np.ndarray, n: int, sw: Swing, frames: np.ndarray) -> np.ndarray:
    """Sample a per-swing curve (given at fractional positions 0..1) at the swing's frames."""
    u = np.clip((frames - sw.t0) / max(sw.t1 - sw.t0, 1e-6), 0, 1)
    src = np.linspace(0.0, 1.0, curve.shape[0])
    if curve.ndim == 1:
        return np.interp(u, src, curve)
    return np.stack([np.interp(u, src, curve[:, k]) for k in range(curve.shape[1])], -1)
