"""Contact sound for the Fetch scenes, synthesized from MuJoCo's contacts (the ``audio`` of ``-RGBDA`` ids).

A touch on a real robot makes a sound; contact microphones hear it ("Play it by Ear", Du et al.
2022; "See, Hear, and Feel", Li et al. 2022; ManiWAV, Liu et al. 2024). This module gives the
Fetch scenes that sound with a modal model in the spirit of ThreeDWorld's PyImpact / Clatter
(Traer, Cusimano & McDermott, DAFx 2019; Agarwal et al., DAFx 2021), written for MuJoCo:

* **Impacts.** When a contact between two bodies begins, or an existing one closes at more than
  :data:`FAST_APPROACH` m/s, each body's material rings: a few exponentially damped sinusoids
  (its *modes*), excited with an amplitude that grows with the normal speed of the impact (the
  impulse, for a given pair of bodies): ``tanh(v_n / SPEED_REF)``. A contact that begins slower
  than :data:`MIN_IMPACT_SPEED` (MuJoCo's soft contacts flicker at rest) does not ring.
* **Scraping.** A contact that slips faster than :data:`MIN_SLIP` m/s in its tangent plane
  (the block on the table, a finger on the block, the fingers dragged over the table) adds
  band-passed noise around each material's scrape band, with an amplitude that grows with slip
  speed and normal force: ``tanh(slip * f_n / SCRAPE_REF)``.
* **Motor hum** (option, off by default): a buzz at about 100 Hz with two harmonics, louder and
  a little higher as the arm's seven joints turn faster. It is the constant background sound a
  real robot has (the distractor the paper's failure modes are about).

Contacts are read after each physics substep, in bulk (one numba call over ``data.contact``,
normal forces decoded from ``efc_force`` as ``mj_contactForce`` does), for the same states the
touch sensors of :class:`semi_envs.fetch.rgbd.FetchRGBDEnv` read (states 1..20 of a step). Contacts
between two robot links, or between two bodies that never move (the table on the floor), are
silent. The sum of all sources passes a ``tanh`` limiter, so samples lie in [-1, 1]; modes that
have rung down below :data:`GATE` stop, so a step in which nothing touches or slides is exactly
silent (all zeros). The noise comes from a generator of its own, drawn from the env's seed, so a
sound never changes the task's random stream: an ``-RGBDA`` env and its ``-RGBD`` twin, seeded
alike, play the same episodes.

Materials (:data:`MATERIALS`; bodies map to them through :func:`body_material`):

============  ==========================  =============================  ==========  ===========
material      bodies                      modes (Hz)                     T60 (ms)    scrape (Hz)
============  ==========================  =============================  ==========  ===========
``block``     ``object*`` (the blocks)    820, 1960, 3400                45          1500
``table``     ``table0``                  210, 480, 1050                 90          700
``finger``    the two finger links        2600, 5100                     20          3200
``gripper``   ``robot0:gripper_link``     1750, 4300, 6800               60          4000
``arm``       every other robot link      600, 1450                      50          2000
``floor``     the world body, ``floor0``  120, 300                       60          400
============  ==========================  =============================  ==========  ===========

Mode ``i`` of a material has gain ``0.6 ** i`` (the lowest loudest); a mode above 0.45 times the
sample rate is dropped. T60 is the time a mode takes to fall by 60 dB.

Example:
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import semi_envs
    >>> env = gym.make("SEMI/FetchPush-RGBDA-v0")
    >>> obs, _ = env.reset(seed=0)
    >>> obs["audio"].shape, obs["audio"].dtype, float(np.abs(obs["audio"]).max())
    ((640,), dtype('float32'), 0.0)
    >>> for _ in range(5):  # the closed fingers rise off the table: nothing touches
    ...     obs, *_ = env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))
    >>> float(np.abs(obs["audio"]).max())
    0.0
    >>> env.close()
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

__all__ = [
    "FAST_APPROACH",
    "GATE",
    "MATERIALS",
    "MIN_IMPACT_SPEED",
    "MIN_SLIP",
    "ContactSound",
    "Material",
    "body_material",
]


@dataclass(frozen=True)
class Material:
    """How a body sounds: its modes (Hz), their T60 (s), and the centre of its scrape band (Hz)."""

    modes: tuple[float, ...]
    t60: float
    scrape_hz: float
    scrape_q: float = 2.0


#: Material name -> :class:`Material` (see the module's table).
MATERIALS: dict[str, Material] = {
    "block": Material((820.0, 1960.0, 3400.0), 0.045, 1500.0),
    "table": Material((210.0, 480.0, 1050.0), 0.090, 700.0),
    "finger": Material((2600.0, 5100.0), 0.020, 3200.0),
    "gripper": Material((1750.0, 4300.0, 6800.0), 0.060, 4000.0),
    "arm": Material((600.0, 1450.0), 0.050, 2000.0),
    "floor": Material((120.0, 300.0), 0.060, 400.0),
}
_MATERIAL_NAMES = tuple(MATERIALS)

#: A contact that begins slower than this (m/s, along its normal) does not ring.
MIN_IMPACT_SPEED = 0.01
#: An existing contact closing faster than this (m/s) rings as a new impact.
FAST_APPROACH = 0.1
#: Below this slip speed (m/s) a contact does not scrape.
MIN_SLIP = 0.005
#: Normal speed (m/s) at which an impact reaches ``tanh(1)`` of its full amplitude.
SPEED_REF = 0.5
#: ``slip * f_n`` (m/s * N) at which scraping reaches ``tanh(1)`` of its full amplitude.
SCRAPE_REF = 2.0
#: Loudness of a full impact, of full scraping and of the motor hum before the limiter.
IMPACT_GAIN, SCRAPE_GAIN, HUM_GAIN = 0.5, 0.25, 0.08
#: A mode whose amplitude falls below this stops (so silence is exact).
GATE = 1e-4
#: Arm speed (sum of the seven joints' |rad/s|) at which the hum reaches ``tanh(1)`` of its loudness.
HUM_SPEED_REF = 2.0

_FINGERS = ("robot0:r_gripper_finger_link", "robot0:l_gripper_finger_link")


def body_material(name: str) -> str:
    """The material of a Fetch scene's body, by name (see the module's table).

    Example:
        >>> body_material("object2"), body_material("robot0:l_gripper_finger_link"), body_material("table0")
        ('block', 'finger', 'table')
    """
    if name.startswith("object"):
        return "block"
    if name == "table0":
        return "table"
    if name in _FINGERS:
        return "finger"
    if name == "robot0:gripper_link":
        return "gripper"
    if name.startswith("robot0:"):
        return "arm"
    return "floor"


# ------------------------------------------------------------------------------------ kernels
@njit(cache=True)
def _read_contacts(ncon, geom, pos, frame, efc_address, dim, efc_force, cvel, subtree_com, geom_body,
                   body_info, pairs, drive, slot, cone):
    """One substep's contacts -> this ``slot``'s impact (``drive[0]``) and scrape (``drive[1]``)
    per material.

    ``body_info`` is (root body, material, is a robot link) per body. ``pairs[0]`` (bodies x
    bodies) holds the previous substep's touching pairs on entry and this one's on exit;
    ``pairs[1]`` and ``pairs[2]`` are scratch (the fastest closing speed per pair, and whether the
    pair touches now).
    """
    nb = pairs.shape[1]
    pairs[2, :, :] = 0.0
    for i in range(ncon):
        b1, b2 = geom_body[geom[i, 0]], geom_body[geom[i, 1]]
        r1, r2 = body_info[b1, 0], body_info[b2, 0]
        if b1 == b2 or (body_info[b1, 2] and body_info[b2, 2]) or (r1 == 0 and r2 == 0):
            continue  # one body, two robot links, or two bodies welded to the world
        # each body's velocity at the contact point (cvel is [rot; lin] at its subtree's com), 2 - 1
        rel = np.zeros(3)
        for side, b, r in ((-1.0, b1, r1), (1.0, b2, r2)):
            dx, dy, dz = pos[i, 0] - subtree_com[r, 0], pos[i, 1] - subtree_com[r, 1], pos[i, 2] - subtree_com[r, 2]
            wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
            rel[0] += side * (cvel[b, 3] + wy * dz - wz * dy)
            rel[1] += side * (cvel[b, 4] + wz * dx - wx * dz)
            rel[2] += side * (cvel[b, 5] + wx * dy - wy * dx)
        nx, ny, nz = frame[i, 0], frame[i, 1], frame[i, 2]  # the normal, from geom1 to geom2
        vn = rel[0] * nx + rel[1] * ny + rel[2] * nz
        sx, sy, sz = rel[0] - vn * nx, rel[1] - vn * ny, rel[2] - vn * nz
        slip = np.sqrt(sx * sx + sy * sy + sz * sz)
        fn = 0.0
        adr = efc_address[i]
        if adr >= 0:
            if cone == 0 and dim[i] > 1:  # pyramidal: the normal force is the sum of the edges
                for k in range(2 * (dim[i] - 1)):
                    fn += efc_force[adr + k]
            else:
                fn = efc_force[adr]
        lo, hi = (b1, b2) if b1 < b2 else (b2, b1)
        if pairs[2, lo, hi] == 0.0 or -vn > pairs[1, lo, hi]:
            pairs[1, lo, hi] = -vn  # > 0: the bodies move toward each other
        pairs[2, lo, hi] = 1.0
        if slip > MIN_SLIP and fn > 0.0:
            drive[1, slot, body_info[b1, 1]] += slip * fn
            drive[1, slot, body_info[b2, 1]] += slip * fn
    for lo in range(nb):
        for hi in range(lo + 1, nb):
            if pairs[2, lo, hi] != 0.0:
                v = pairs[1, lo, hi]
                if (pairs[0, lo, hi] == 0.0 and v > MIN_IMPACT_SPEED) or v > FAST_APPROACH:
                    amp = np.tanh(v / SPEED_REF)
                    for m in (body_info[lo, 1], body_info[hi, 1]):
                        if amp > drive[0, slot, m]:
                            drive[0, slot, m] = amp
            pairs[0, lo, hi] = pairs[2, lo, hi]


@njit(cache=True)
def _render(drive, hum, noise, mode_material, mode_rot, mode_gain, mode_state, bp_coef, bp_state,
            hum_state, edges, gains, out):
    """Synthesize one step into ``out``; the oscillator and filter states carry over.

    ``gains`` = (impact, scrape, hum); ``noise`` is unit-variance noise per material, read only
    where a material scrapes or its filter still rings.
    """
    impact, scrape = drive[0], drive[1]
    impact_gain, scrape_gain, hum_gain = gains[0], gains[1], gains[2]
    n_slots, n_mat = scrape.shape
    n_modes = mode_material.shape[0]
    for s in range(n_slots):
        start, stop = edges[s], edges[s + 1]
        for j in range(n_modes):  # impacts add to the ringing modes (sine phase: no click)
            a = impact[s, mode_material[j]]
            if a > 0.0:
                mode_state[j] += 1j * impact_gain * mode_gain[j] * a
        for j in range(n_modes):
            z = mode_state[j]
            if z.real * z.real + z.imag * z.imag < GATE * GATE:
                mode_state[j] = 0.0
                continue
            r = mode_rot[j]
            for t in range(start, stop):
                out[t] += z.imag
                z *= r
            mode_state[j] = z
        for m in range(n_mat):
            level = scrape_gain * np.tanh(scrape[s, m] / SCRAPE_REF)
            b0, a1, a2 = bp_coef[m, 0], bp_coef[m, 1], bp_coef[m, 2]
            x1, x2, y1, y2 = bp_state[m, 0], bp_state[m, 1], bp_state[m, 2], bp_state[m, 3]
            if level == 0.0 and abs(y1) < GATE and abs(y2) < GATE:
                bp_state[m, :] = 0.0
                continue
            for t in range(start, stop):
                x = level * noise[m, t]
                y = b0 * (x - x2) - a1 * y1 - a2 * y2  # RBJ band-pass, constant peak gain
                x2, x1, y2, y1 = x1, x, y1, y
                out[t] += y
            bp_state[m, 0], bp_state[m, 1], bp_state[m, 2], bp_state[m, 3] = x1, x2, y1, y2
        if hum[s] > 0.0:
            level = hum_gain * hum[s]
            step = hum_state[1]
            for t in range(start, stop):
                ph = hum_state[0]
                out[t] += level * (np.sin(ph) + 0.5 * np.sin(2 * ph) + 0.25 * np.sin(3 * ph))
                hum_state[0] = (ph + step) % (2 * np.pi)
    for t in range(out.shape[0]):
        out[t] = np.tanh(out[t])


# ------------------------------------------------------------------------------------ the synthesizer
class ContactSound:
    """The sound of one Fetch scene, step by step: read contacts after each substep, then render.

    Args:
        model: the scene's ``MjModel``.
        sample_rate: samples per second.
        substeps: physics substeps a step (the window is ``sample_rate * substeps * timestep``).
        motor_hum: add the arm's motor hum.

    Use: :meth:`reset` after the scene is reset, :meth:`read` after each substep's forward pass
    (``slot`` 0 .. ``substeps - 1``), :meth:`render` once a step for its ``(window,)`` samples.
    """

    def __init__(self, model: mujoco.MjModel, sample_rate: int, substeps: int, motor_hum: bool = False) -> None:
        self.model = model
        self.sample_rate = int(sample_rate)
        self.substeps = int(substeps)
        self.motor_hum = bool(motor_hum)
        self.window = int(round(self.sample_rate * self.substeps * model.opt.timestep))
        if self.window < self.substeps:
            raise ValueError(f"sample_rate={sample_rate} gives fewer samples a step ({self.window}) than "
                             f"substeps ({self.substeps}); use 4000 Hz or more.")
        self.edges = np.round(np.linspace(0, self.window, self.substeps + 1)).astype(np.int64)
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "world" for b in range(model.nbody)]
        self.materials = [body_material(n) for n in names]
        self.body_info = np.stack([model.body_rootid, [_MATERIAL_NAMES.index(m) for m in self.materials],
                                   [n.startswith("robot0:") for n in names]], axis=1).astype(np.int64)
        self.geom_body = model.geom_bodyid.astype(np.int64)
        self.cone = int(model.opt.cone)
        nyquist = 0.45 * self.sample_rate
        mats, rots, gains = [], [], []
        for m, mat in enumerate(MATERIALS.values()):
            decay = np.log(1000.0) / mat.t60  # amplitude falls 60 dB in t60
            for i, f in enumerate(mat.modes):
                if f < nyquist:
                    mats.append(m)
                    rots.append(np.exp((-decay + 2j * np.pi * f) / self.sample_rate))
                    gains.append(0.6**i)
        self.mode_material = np.array(mats, np.int64)
        self.mode_rot = np.array(rots, np.complex128)
        self.mode_gain = np.array(gains, np.float64)
        self.bp_coef = np.zeros((len(MATERIALS), 3))
        for m, mat in enumerate(MATERIALS.values()):
            w0 = 2 * np.pi * min(mat.scrape_hz, nyquist) / self.sample_rate
            alpha = np.sin(w0) / (2 * mat.scrape_q)
            a0 = 1 + alpha
            self.bp_coef[m] = (alpha / a0, -2 * np.cos(w0) / a0, (1 - alpha) / a0)
        arm = [j for j in range(model.njnt) if names[model.jnt_bodyid[j]].startswith("robot0:")
               and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and "finger" not in names[model.jnt_bodyid[j]]]
        self.arm_dofs = model.jnt_dofadr[arm].astype(np.int64)
        nb, n_mat = model.nbody, len(MATERIALS)
        self._pairs = np.zeros((3, nb, nb))
        self._drive = np.zeros((2, self.substeps, n_mat))  # impact, scrape
        self._quiet = np.zeros((n_mat, self.window))
        self._gains = np.array([IMPACT_GAIN, SCRAPE_GAIN, HUM_GAIN])
        self._hum = np.zeros(self.substeps)
        self._mode_state = np.zeros(len(mats), np.complex128)
        self._bp_state = np.zeros((n_mat, 4))
        self._hum_state = np.zeros(2)
        self.rng = np.random.default_rng(0)

    def reset(self, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Silence, and take the scene's current contacts as already touching (no impact at reset)."""
        self.rng = rng
        self._mode_state[:] = 0.0
        self._bp_state[:] = 0.0
        self._hum_state[:] = 0.0
        self._pairs[:] = 0.0
        self._clear()
        self.read(data, 0)
        self._clear()

    def get_state(self) -> tuple:
        """What rings on into the next step (modes, filters, hum, touching pairs) and the noise
        generator's state, for :meth:`set_state`."""
        return (self.rng.bit_generator.state, self._pairs.copy(), self._mode_state.copy(), self._bp_state.copy(),
                self._hum_state.copy())

    def set_state(self, state: tuple) -> None:
        """Continue from :meth:`get_state`'s state (the noise from a generator of its own again)."""
        rng_state, pairs, modes, bands, hum = state
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = rng_state
        self._pairs[:], self._mode_state[:], self._bp_state[:], self._hum_state[:] = pairs, modes, bands, hum
        self._clear()

    def _clear(self) -> None:
        self._drive[:] = 0.0
        self._hum[:] = 0.0

    def read(self, data: mujoco.MjData, slot: int) -> None:
        """Read the contacts of the state ``data`` holds (after a forward pass) into ``slot``."""
        c = data.contact
        _read_contacts(data.ncon, c.geom, c.pos, c.frame, c.efc_address, c.dim, data.efc_force, data.cvel,
                       data.subtree_com, self.geom_body, self.body_info, self._pairs, self._drive, slot, self.cone)
        if self.motor_hum:
            self._hum[slot] = np.tanh(np.abs(data.qvel[self.arm_dofs]).sum() / HUM_SPEED_REF)

    def render(self) -> np.ndarray:
        """The step's ``(window,)`` float32 samples in [-1, 1], from the slots read since the last call."""
        out = np.zeros(self.window)
        if self.motor_hum:
            speed = float(self._hum.mean())
            self._hum_state[1] = 2 * np.pi * (90.0 + 30.0 * speed) / self.sample_rate
        noise = self._quiet
        if self._drive[1].any() or self._bp_state.any():  # uniform noise of unit variance
            noise = (self.rng.random((len(MATERIALS), self.window)) - 0.5) * np.sqrt(12.0)
        self._gains[:] = IMPACT_GAIN, SCRAPE_GAIN, HUM_GAIN  # the module's values as they are now
        _render(self._drive, self._hum, noise, self.mode_material, self.mode_rot, self.mode_gain, self._mode_state,
                self.bp_coef, self._bp_state, self._hum_state, self.edges, self._gains, out)
        self._clear()
        return out.astype(np.float32)
