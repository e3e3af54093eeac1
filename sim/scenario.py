"""The pick-and-place scenario: phases, the closed loop, grasp monitoring.

Phases (thesis 5-6, 6; SPEC section 7), each with its start time in the result:

1. ``settle``  the item rests on the pick box floor between the open fingers;
2. ``close``   both fingers close at a limited joint speed (joint PD, gravity compensated)
               until both pads feel contact; each finger stops where it touches;
3. ``squeeze`` computed torque takes over; the reference force ramps to its initial value
               (ramped: pure force control onto the item gives an impact spike);
4. ``load``    (default on; not in the thesis) the palm lifts the item slowly off the floor
               (20 mm at 50 mm/s) while extremum seeking runs with a high probing gain, so the
               grip force reaches what the item's weight needs before any fast motion
               (the "load" phase of Romano et al. 2011; docs/results.md says why);
5. ``excite``  (optional) the shake before transport (thesis 6-4);
6. ``transport`` the triangle path to the place box (starting from the lifted point);
7. ``hold``    at the place location.

Per control tick (one physics step): pybullet -> :class:`sim.sensors.PadSensors` ->
:class:`~sdh_control.measurement.Measurement` -> estimator, slip filters, extremum seeking,
computed torque (all ``sdh_control``) -> torques -> pybullet. The controller sees only the
measurement. The grasp is monitored every step: a lost item (a finger without pad contact
for ``loss_window_s``, or the item below the fingertips) is reported at once with its time;
a diverging simulation (NaN, penetration beyond half the radius, runaway speed) is stopped
and reported as diverged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sdh_control.computed_torque import ComputedTorque, CTGains, ObjectModel, max_grip_force
from sdh_control.estimation import MassAdaptation, ObjectEstimator
from sdh_control.extremum_seeking import ESCParams, ExtremumSeeking, plan_excitation
from sdh_control.model import HandModel
from sdh_control.tactile import SlipFilter, SlipFilterParams
from sdh_control.trajectory import Hold, PalmTrajectory, PickAndPlacePath, synchronised_segment
from sim.builders import Item, build_product, rest_centre_height
from sim.friction import FrictionModel, FrictionSwitch
from sim.products import Product
from sim.sensors import PadSensors
from sim.world import World, WorldConfig

__all__ = ["ScenarioConfig", "RunResult", "run_scenario", "PHASES"]

PHASES = ("settle", "close", "squeeze", "load", "excite", "transport", "hold")

# Geometry of the planar SDH used for placing the palm (sim side, like a vision system would)
_A, _B, _C, _L2, _E = 0.02858, 0.098, 0.0865, 0.0685, 0.01283
_DIST_PAD_START = 0.005


def _positive(value: float, name: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything one pick-and-place run needs.

    Attributes
    ----------
    product: the (true) item.
    dt_s: physics and control step [s].
    kp, kd: computed-torque gains [1/s^2], [1/s].
    gamma: extremum-seeking gain [N/m]; fn_init_n: initial reference [N].
    load_phase: lift the item slowly before transport with ``gamma_load`` (see above).
    load_lift_m, load_speed_m_s: height [m] and speed [m/s] of that lift.
    load_hold_s: pause at the top of the lift [s].
    gamma_load: extremum-seeking gain during the load phase [N/m].
    mass_rate, mass_rate_load: gain of the online mass estimate [kg/(m s)] after and during
        the load phase (0: the nominal mass only); it does not run during the squeeze, when
        the floor carries the item.
    slip_on_m_s, slip_off_m_s: filtered slip above which a slip event starts, and below which
        it ends [m/s]; when one ends, the desired pose is re-captured where the item now sits
        (restoring the old pose would roll the item along the pads and read as more slip).
    constant_force_n: when set, no high level: the reference stays at this value [N].
    excite: shake before transport.
    mu_static, mu_kinetic: gripper-item friction (default: the product's).
    slip_cutoff_hz: slip low-pass cut-off [Hz].
    nominal: the controller's object model (never the true item).
    settle_s, close_timeout_s, squeeze_s, hold_s: phase durations [s].
    close_speed_rad_s: finger closing speed [rad/s].
    loss_window_s: a finger without pad contact this long means the item is lost [s].
    ground_truth_estimate: use the simulator's true object pose instead of the pads (for
        comparison only; never the default).
    compensate_finger_squeeze: see :class:`~sdh_control.computed_torque.ComputedTorque`.
    record_every: keep every n-th step in the time series.
    """

    product: Product
    dt_s: float = 0.0005
    kp: float = 100.0
    kd: float = 500.0
    gamma: float = 50.0
    fn_init_n: float = 2.45
    constant_force_n: float | None = None
    load_phase: bool = True
    load_lift_m: float = 0.02
    load_speed_m_s: float = 0.05
    gamma_load: float = 1000.0
    load_hold_s: float = 0.1
    mass_rate: float = 100.0
    mass_rate_load: float = 1000.0
    slip_on_m_s: float = 0.005
    slip_off_m_s: float = 0.001
    excite: bool = False
    mu_static: float | None = None
    mu_kinetic: float | None = None
    slip_cutoff_hz: float = 250.0
    nominal: ObjectModel = field(default_factory=ObjectModel)
    settle_s: float = 0.1
    close_timeout_s: float = 1.5
    squeeze_s: float = 0.3
    hold_s: float = 0.5
    close_speed_rad_s: float = 0.6
    loss_window_s: float = 0.02
    ground_truth_estimate: bool = False
    compensate_finger_squeeze: bool = True
    record_every: int = 1

    def __post_init__(self) -> None:
        WorldConfig(dt_s=self.dt_s)  # validates dt_s
        CTGains(self.kp, self.kd)
        ESCParams(self.gamma, self.fn_init_n)
        ESCParams(self.gamma_load, self.fn_init_n)
        _positive(self.load_lift_m, "load_lift_m")
        _positive(self.load_speed_m_s, "load_speed_m_s")
        _positive(self.load_hold_s, "load_hold_s")
        for name in ("mass_rate", "mass_rate_load"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
        _positive(self.slip_on_m_s, "slip_on_m_s")
        _positive(self.slip_off_m_s, "slip_off_m_s")
        if self.slip_off_m_s >= self.slip_on_m_s:
            raise ValueError("slip_off_m_s must be below slip_on_m_s")
        if self.constant_force_n is not None:
            _positive(self.constant_force_n, "constant_force_n")
        for name in ("mu_static", "mu_kinetic"):
            if getattr(self, name) is not None:
                _positive(getattr(self, name), name)
        for name in ("slip_cutoff_hz", "settle_s", "close_timeout_s", "squeeze_s", "hold_s",
                     "close_speed_rad_s", "loss_window_s"):
            _positive(getattr(self, name), name)
        SlipFilterParams(self.slip_cutoff_hz, 1.0 / self.dt_s)
        if not (isinstance(self.record_every, int) and self.record_every >= 1):
            raise ValueError(f"record_every must be a positive integer, got {self.record_every!r}")

    @property
    def friction(self) -> FrictionModel:
        gf = self.product.gripper_friction
        return FrictionModel(
            mu_static=gf.mu_static if self.mu_static is None else self.mu_static,
            mu_kinetic=gf.mu_kinetic if self.mu_kinetic is None else self.mu_kinetic,
        )


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run: scalars and time series (see :mod:`sim.metrics`)."""

    config: ScenarioConfig
    held: bool
    lost_at_s: float | None
    lost_reason: str | None
    diverged: bool
    diverged_reason: str | None
    phases: dict[str, float]
    series: dict[str, np.ndarray]
    sim_time_s: float
    wall_time_s: float
    steps: int


class _Recorder:
    """Preallocated time series, filled one row per recorded step."""

    FIELDS = (
        "t", "phase", "fn_ref", "fn_meas", "fn_true", "gqm", "slip_raw_1", "slip_raw_2",
        "slip_f_1", "slip_f_2", "palm_x", "palm_z", "item_x", "item_z", "est_x", "est_z",
        "pen_max", "tau_1", "tau_2", "tau_3", "tau_4", "kinetic",
        "q_1", "q_2", "q_3", "q_4", "mass_est",
        "c1_x", "c1_z", "c1_fx", "c1_fz", "c2_x", "c2_z", "c2_fx", "c2_fz",
    )

    def __init__(self, n: int, n_spheres: int) -> None:
        self.data = {k: np.full(n, np.nan) for k in self.FIELDS}
        self.spheres = np.full((n, n_spheres, 2), np.nan)
        self.n = 0

    def add(self, spheres: np.ndarray, **values: float) -> None:
        i = self.n
        if i >= len(self.data["t"]):
            for k, arr in self.data.items():
                self.data[k] = np.concatenate([arr, np.full(len(arr), np.nan)])
            self.spheres = np.concatenate([self.spheres, np.full_like(self.spheres, np.nan)])
        for k, v in values.items():
            self.data[k][i] = v
        self.spheres[i] = spheres
        self.n += 1

    def result(self) -> dict[str, np.ndarray]:
        out = {k: v[: self.n].copy() for k, v in self.data.items()}
        out["spheres_xz"] = self.spheres[: self.n].copy()
        return out


def _grasp_pose(radius: float) -> tuple[float, float]:
    """Proximal angle with the distal phalanx vertical touching a sphere of ``radius`` at
    its equator, and the distance along the distal phalanx at which it touches [m]."""
    s = (_A - _E - radius) / _C
    theta = math.asin(max(-0.99, min(0.99, s)))
    d_contact = max(0.02628, _L2 - radius + 0.006)  # keep the fingertip off the floor
    return theta, min(d_contact, _DIST_PAD_START + 0.040)


def run_scenario(config: ScenarioConfig, *, world_config: WorldConfig | None = None, progress=None) -> RunResult:
    """Run one pick and place; never raises for a lost item or a diverging simulation."""
    wall0 = time.perf_counter()
    product = config.product
    dt = config.dt_s
    radius = product.grip_radius_m
    z_centre = rest_centre_height(product) - product.grip_mass_kg * 9.81 / product.grip_stiffness_n_per_m
    theta_c, d_contact = _grasp_pose(radius)
    palm_z = z_centre + d_contact + _B + _C * math.cos(theta_c)
    theta_open = theta_c - 0.25
    finger_open = (theta_open, -theta_open, theta_open, -theta_open)
    wc = WorldConfig(dt_s=dt) if world_config is None else world_config
    world = World(wc, carriage_start=(0.0, palm_z), finger_start=finger_open)
    try:
        item = build_product(world, product, (0.0, rest_centre_height(product)))
        return _run(config, world, item, palm_z, finger_open, wall0, progress)
    finally:
        world.close()


def _run(config: ScenarioConfig, world: World, item: Item, palm_z: float, finger_open, wall0: float, progress) -> RunResult:
    dt = config.dt_s
    product = config.product
    radius = product.grip_radius_m
    model = HandModel()
    effort = model.limits.effort_nm
    sensors = PadSensors(world, item.radius_of)
    friction = FrictionSwitch(world, item.item_lateral, config.friction)
    estimator = ObjectEstimator(model)
    ct = ComputedTorque(model, config.nominal, CTGains(config.kp, config.kd), config.compensate_finger_squeeze)
    esc = ExtremumSeeking(ESCParams(config.gamma, config.fn_init_n))
    mass = MassAdaptation(config.nominal.mass_kg, config.mass_rate)
    slip_params = SlipFilterParams(config.slip_cutoff_hz, 1.0 / dt)
    slip = [SlipFilter(slip_params) for _ in range(4)]
    fi = model.finger_idx
    kp_joint, kd_joint = 8.0, 0.06  # closing PD [N m/rad], [N m s/rad]; kd dt / I_distal ~ 0.2
    q_ref = np.array(finger_open, dtype=float)
    stopped = [False, False]
    phases: dict[str, float] = {"settle": 0.0}
    phase = "settle"
    t_phase = 0.0
    trajectory: PalmTrajectory | None = None
    palm_start = (0.0, palm_z)
    x_offset = None  # desired object pose relative to the palm (x, z, phi)
    fn_squeeze0 = 0.0
    lost_at = None
    lost_reason = None
    diverged_reason = None
    no_contact_since = [None, None]
    n_est = int((config.settle_s + config.close_timeout_s + config.squeeze_s + 3.5 + config.hold_s) / dt / config.record_every) + 16
    n_spheres = len(item.positions(world))
    radii = np.array([r for b in item.bodies for r in b.radii_m])
    rec = _Recorder(n_est, n_spheres)
    fn_ref = 0.0
    t_end = math.inf
    load_lift_end = -1.0
    slipping = False
    reanchors = 0
    step = 0
    while True:
        t = world.time_s
        meas, contacts = sensors.measure()
        friction.update(contacts)
        # --- slip (per pad, along the phalanx), then per finger
        raw = [0.0] * 4
        filt = [0.0] * 4
        for i, pad in enumerate(meas.pads):
            raw[i], filt[i] = slip[i].update(pad.cop_m[0], pad.in_contact)
        eta = (filt[0] + filt[1], filt[2] + filt[3])
        eta_raw = (raw[0] + raw[1], raw[2] + raw[3])
        q, v = meas.q, meas.v
        palm = (q[0], q[1])
        # --- phase logic and palm set-point
        if phase == "settle" and t >= config.settle_s:
            phase, t_phase = "close", t
            phases["close"] = t
        elif phase == "close":
            for f in (1, 2):
                if not stopped[f - 1] and meas.finger_in_contact(f):
                    stopped[f - 1] = True
                    q_ref[2 * (f - 1) : 2 * f] = q[fi][2 * (f - 1) : 2 * f]
            if all(stopped):
                est = estimator.estimate(meas)
                if est.valid:
                    phase, t_phase = "squeeze", t
                    phases["squeeze"] = t
                    x_offset = est.pose - np.array([palm[0], palm[1], 0.0])
                    fn_squeeze0 = meas.grip_force_n
            elif t - t_phase > config.close_timeout_s:
                lost_at, lost_reason = t, "fingers closed without feeling the item"
                break
        elif phase == "squeeze" and t - t_phase >= config.squeeze_s:
            trajectory, starts = _palm_plan(config, t, palm_start)
            t_end = trajectory.t_end
            load_lift_end = starts.pop("_lift_end", -1.0)
            phase = next(iter(starts))
            phases.update(starts)
        elif trajectory is not None:
            for name, start in phases.items():
                if PHASES.index(name) > PHASES.index(phase) and t >= start:
                    if phase == "load" and x_offset is not None:
                        # the item is lifted: its grasp pose, as it is now, is the one to hold
                        est_now = estimator.estimate(meas)
                        if est_now.valid:
                            x_offset = est_now.pose - np.array([palm[0], palm[1], 0.0])
                    phase = name
        if t >= t_end:
            break
        if trajectory is not None:
            pos_d, vel_d, acc_d = trajectory.sample(t)
        else:
            pos_d, vel_d, acc_d = palm_start, (0.0, 0.0), (0.0, 0.0)
        world.set_carriage(pos_d, vel_d)
        # --- finger torques
        gqm = math.nan
        if phase in ("settle", "close"):
            if phase == "close":
                for f in (1, 2):
                    if not stopped[f - 1]:
                        j = 2 * (f - 1)
                        q_ref[j] = min(q_ref[j] + config.close_speed_rad_s * dt, 1.2)
                        q_ref[j + 1] = -q_ref[j]
            tau = model.gravity(q)[fi] + kp_joint * (q_ref - q[fi]) - kd_joint * v[fi]
            tau = np.clip(tau, -effort, effort)
        else:
            est = estimator.estimate(meas)
            if not est.valid:
                tau = model.gravity(q)[fi]
            else:
                if config.constant_force_n is not None:
                    fn_target = config.constant_force_n
                else:
                    fn_target = esc.fn_ref_n
                if phase == "squeeze":
                    ramp = min(1.0, (t - t_phase) / (0.5 * config.squeeze_s))
                    fn_ref = fn_squeeze0 + ramp * (fn_target - fn_squeeze0)
                else:
                    fn_ref = fn_target
                pose, twist = est.pose, est.twist
                if config.ground_truth_estimate:
                    pose, twist = _true_pose(world, item, est.pose[2]), est.twist
                x_d = np.array([pos_d[0] + x_offset[0], pos_d[1] + x_offset[1], x_offset[2]])
                xdot_d = np.array([vel_d[0], vel_d[1], 0.0])
                xddot_d = np.array([acc_d[0], acc_d[1], 0.0])
                # a slip event ends: the item sits elsewhere on the pads; hold it there
                slip_now = max(abs(eta[0]), abs(eta[1]))
                if slip_now > config.slip_on_m_s:
                    slipping = True
                elif slipping and slip_now < config.slip_off_m_s:
                    slipping = False
                    reanchors += 1
                    x_offset = est.pose - np.array([palm[0], palm[1], 0.0])
                    x_d = np.array([pos_d[0] + x_offset[0], pos_d[1] + x_offset[1], x_offset[2]])
                res = ct.compute(q, v, est.contacts, pose, twist, x_d, xdot_d, xddot_d, fn_ref,
                                 carriage_acc=np.array(acc_d), kinematics=est.kinematics,
                                 object_mass_kg=mass.mass_kg)
                # mass from the pose error while the item sits still on the pads; not during
                # a slip, when the pose error says where the item slid to, not what it weighs
                if phase != "squeeze" and not slipping:
                    mass.rate = config.mass_rate_load if phase == "load" else config.mass_rate
                    mass.update(res.error[1], dt)
                tau = res.tau_nm
                gqm = est.kinematics.quality().q2
                if config.constant_force_n is None and phase != "squeeze":
                    esc.update(eta[0], eta[1], dt, max_grip_force(res, fn_ref, effort),
                               gamma=config.gamma_load if t < load_lift_end else None)
        world.set_finger_torques(tau)
        item.apply_internal_forces(world)
        # --- monitoring
        centre = item.grip_centre(world)
        pen = max((c.penetration_m for c in contacts), default=0.0)
        if not np.all(np.isfinite(centre)) or not np.all(np.isfinite(tau)):
            diverged_reason = f"non-finite state at t = {t:.4f} s"
            break
        if pen > 0.5 * radius:
            diverged_reason = f"penetration {pen * 1000:.1f} mm exceeds half the radius at t = {t:.4f} s"
            break
        if phase in ("squeeze", "excite", "transport", "hold"):
            for f in (1, 2):
                if meas.finger_in_contact(f):
                    no_contact_since[f - 1] = None
                elif no_contact_since[f - 1] is None:
                    no_contact_since[f - 1] = t
            gone = [s for s in no_contact_since if s is not None and t - s >= config.loss_window_s]
            if gone:
                lost_at, lost_reason = min(gone), "a finger lost contact with the item"
                break
            tip_z = palm[1] - _B - _C - _L2
            if centre[2] < tip_z:
                lost_at, lost_reason = t, "item dropped below the fingertips"
                break
        if step % config.record_every == 0:
            fn_true = sum(c.normal_force_n for c in contacts)
            cf = _finger_contact_summary(contacts)
            rec.add(
                item.positions(world)[:, [0, 2]],
                q_1=q[2], q_2=q[3], q_3=q[4], q_4=q[5], mass_est=mass.mass_kg,
                c1_x=cf[0][0], c1_z=cf[0][1], c1_fx=cf[0][2], c1_fz=cf[0][3],
                c2_x=cf[1][0], c2_z=cf[1][1], c2_fx=cf[1][2], c2_fz=cf[1][3],
                t=t, phase=PHASES.index(phase), fn_ref=fn_ref if phase not in ("settle", "close") else math.nan,
                fn_meas=meas.grip_force_n, fn_true=fn_true, gqm=gqm,
                slip_raw_1=eta_raw[0], slip_raw_2=eta_raw[1], slip_f_1=eta[0], slip_f_2=eta[1],
                palm_x=palm[0], palm_z=palm[1], item_x=centre[0], item_z=centre[2],
                est_x=math.nan, est_z=math.nan, pen_max=pen,
                tau_1=tau[0], tau_2=tau[1], tau_3=tau[2], tau_4=tau[3],
                kinetic=float(sum(friction.kinetic.values())),
            )
        world.step()
        step += 1
        if progress is not None and step % 2000 == 0:
            progress(world.time_s)
    diverged = diverged_reason is not None
    held = (not diverged) and lost_at is None and phase == "hold"
    series = rec.result()
    series["radii_m"] = radii
    return RunResult(
        config=config,
        held=held,
        lost_at_s=lost_at,
        lost_reason=lost_reason,
        diverged=diverged,
        diverged_reason=diverged_reason,
        phases=phases,
        series=series,
        sim_time_s=world.time_s,
        wall_time_s=time.perf_counter() - wall0,
        steps=step,
    )


def _palm_plan(config: ScenarioConfig, t0: float, start: tuple[float, float]) -> tuple[PalmTrajectory, dict[str, float]]:
    """The palm's motion after the squeeze: [load lift] [shake] path hold, back to back;
    returns it and the start time of each phase."""
    segments = []
    starts: dict[str, float] = {}
    t = t0
    pos = start
    if config.load_phase:
        top = (start[0], start[1] + config.load_lift_m)
        lift = synchronised_segment(start, top, a_path=0.5, v_path=config.load_speed_m_s)
        segments.append((t, lift))
        starts["load"] = t
        t += lift.duration
        starts["_lift_end"] = t
        segments.append((t, Hold(top, config.load_hold_s)))  # let the grip settle
        t += config.load_hold_s
        pos = top
    path_t0 = t + (0.8 if config.excite else 0.0)
    path = PickAndPlacePath(x0=pos[0], z0=pos[1], t0=path_t0)
    if config.excite:
        segments.append((t, plan_excitation(path, t0=t)))
        starts["excite"] = t
    segments.append((path.t0, path))
    starts["transport"] = path.t0
    segments.append((path.t_end, Hold(path.end_pos, config.hold_s)))
    starts["hold"] = path.t_end
    return PalmTrajectory(phases=tuple(segments)), starts


def _finger_contact_summary(contacts) -> list[tuple[float, float, float, float]]:
    """Per finger: force-weighted contact point (x, z) and total contact force on the item
    (normal plus friction, world x, z) [m, N]; NaN without contact."""
    out = []
    for f in ("f1_", "f2_"):
        cs = [c for c in contacts if c.phalanx.startswith(f)]
        total = sum(c.normal_force_n for c in cs)
        if total <= 0:
            out.append((math.nan, math.nan, 0.0, 0.0))
            continue
        p = sum(c.normal_force_n * c.point for c in cs) / total
        force = sum(-c.normal_force_n * c.normal - c.friction_n for c in cs)
        out.append((float(p[0]), float(p[2]), float(force[0]), float(force[2])))
    return out


def _true_pose(world: World, item: Item, phi: float) -> np.ndarray:
    c = item.grip_centre(world)
    return np.array([c[0], c[2], phi])
