"""Per-motion performer style: tempo, amplitude, arm swing, posture, stance.

Real corpora have many performers; no two walks in HumanML3D are the same.  Each
synthetic motion draws one ``MotionStyle`` (scaled by ``SynthConfig.style_noise``) that every
primitive of the motion reads: tempo stretches durations, amplitude scales excursions,
arm swing scales the locomotion arm swing, and posture sets the neutral spine, head, arm
and knee angles the actions are added to.  The standing pelvis height follows from the
knee bend and the target skeleton's leg lengths, so the feet touch the floor exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t2mlab.data.synthetic import body

DEG = np.pi / 180.0


@dataclass(frozen=True)
class MotionStyle:
    """How one performer moves (angles in radians, lengths in metres)."""

    heading0: float = 0.0  # initial facing (the representation re-faces every clip to +Z anyway)
    tempo: float = 1.0  # > 1 is slower (durations are multiplied by it)
    amplitude: float = 1.0  # scales action excursions
    arm_swing: float = 1.0  # scales locomotion arm swing
    slouch: float = 4 * DEG  # forward spine bend
    head_pitch: float = 3 * DEG  # head nod (+ = looking down)
    arm_abduction: float = 6 * DEG  # arms held away from the body
    elbow_flex: float = 12 * DEG
    knee_bend: float = 6 * DEG  # standing knee flexion
    stance_width: float = 0.09  # lateral distance of each toe from the root path
    toe_out: float = 6 * DEG  # feet turned outward
    foot_pitch: float = 23 * DEG  # ankle->toe bone below horizontal when standing
    heel_raise: float = 24 * DEG  # extra toe-down pitch at push-off
    step_scale: float = 1.0  # stride length factor

    @property
    def toe_forward(self) -> float:
        """Toe ahead of the hip so that the ankle sits under it."""
        return float(body.FOOT_LEN[1] * np.cos(self.foot_pitch))

    @property
    def ankle_height(self) -> float:
        return float(body.FOOT_LEN[1] * np.sin(self.foot_pitch))

    @property
    def stand_height(self) -> float:
        """Pelvis height standing with ``knee_bend`` on the shorter (right) leg, toes on the floor."""
        l1, l2 = body.THIGH_LEN[1], body.SHIN_LEN[1]
        d = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(self.knee_bend))
        d = min(d, (body.MAX_REACH - 0.0005) * (l1 + l2))
        dx = self.stance_width - abs(body.HIP_OFFSET[1][0])
        vertical = np.sqrt(d * d - dx * dx)
        return float(self.ankle_height + vertical - body.HIP_OFFSET[1][1])

    def posture_angles(self) -> np.ndarray:
        """Neutral joint Euler angles (J, 3) this performer's actions are added to."""
        a = np.zeros((22, 3))
        a[3, 0] = a[6, 0] = a[9, 0] = self.slouch / 3
        a[12, 0] = self.head_pitch / 2
        a[15, 0] = self.head_pitch / 2
        a[16, 2], a[17, 2] = self.arm_abduction, -self.arm_abduction  # shoulders (bone to elbow)
        a[18, 0] = a[19, 0] = -self.elbow_flex  # elbows (bone to wrist)
        return a

    def pelvis_angles(self) -> np.ndarray:
        return np.array([self.slouch * 0.5, 0.0, 0.0])


def sample_style(rng: np.random.Generator, noise: float = 1.0) -> MotionStyle:
    """Draw a performer; ``noise`` = 0 returns the default style (apart from the heading)."""

    def jitter(mean: float, sd: float, lo: float, hi: float) -> float:
        return float(np.clip(mean + noise * sd * rng.standard_normal(), lo, hi))

    return MotionStyle(
        heading0=float(rng.uniform(-np.pi, np.pi)),
        tempo=jitter(1.0, 0.09, 0.75, 1.3),
        amplitude=jitter(1.0, 0.1, 0.7, 1.3),
        arm_swing=jitter(1.0, 0.25, 0.3, 1.7),
        slouch=jitter(4 * DEG, 3 * DEG, -3 * DEG, 14 * DEG),
        head_pitch=jitter(3 * DEG, 4 * DEG, -8 * DEG, 15 * DEG),
        arm_abduction=jitter(6 * DEG, 3 * DEG, 0.0, 16 * DEG),
        elbow_flex=jitter(12 * DEG, 5 * DEG, 2 * DEG, 28 * DEG),
        knee_bend=jitter(6 * DEG, 2 * DEG, 5 * DEG, 14 * DEG),
        stance_width=jitter(0.095, 0.012, 0.07, 0.13),
        toe_out=jitter(6 * DEG, 4 * DEG, -4 * DEG, 18 * DEG),
        foot_pitch=jitter(23 * DEG, 2 * DEG, 18 * DEG, 28 * DEG),
        heel_raise=jitter(24 * DEG, 4 * DEG, 12 * DEG, 34 * DEG),
        step_scale=jitter(1.0, 0.08, 0.8, 1.2),
    )
