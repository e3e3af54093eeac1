"""The pick-and-place scenario: phases, the closed loop, grasp monitoring.

Phases (thesis 5-6, 6; SPEC section 7), each with its start time in the result:

1. ``settle``    the item rests on the pick box floor between the open fingers;
2. ``close``     both fingers close at a limited speed until both pads feel contact;
3. ``squeeze``   computed torque takes over; the reference force ramps to its initial value
                 (ramped: pure force control onto the item gives an impact spike);
4. ``load``      (default on; not in the thesis) the palm tugs the item straight up and back
                 (one excitation cycle, zero net motion) as long as the pads slide along it,
                 then lifts it slowly off the floor (20 mm at 50 mm/s), while extremum seeking
                 probes with a high gain, so the grip force carries the item's weight before
                 any fast motion (the "load" phase of Romano et al. 2011; docs/results.md);
5. ``excite``    (optional) the shake before transport (thesis 6-4);
6. ``transport`` the triangle path to the place box (from the lifted point);
7. ``hold``      at the place location.

Per control tick (one physics step): pybullet -> :class:`sim.sensors.PadSensors` ->
:class:`~sdh_control.measurement.Measurement` -> :class:`~sdh_control.grasp_controller.
GraspController` (pure ``sdh_control``) -> torques -> pybullet. The controller sees only the
measurement and the palm set-point. The grasp is monitored every step: a lost item (a finger
without pad contact for ``loss_window_s``, or the item below the fingertips) is reported at
once with its time; a diverging simulation (NaN, penetration beyond half the radius) is stopped
and reported as diverged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
import numpy as np

from sdh_control.extremum_seeking import plan_excitation
from sdh_control.grasp_controller import GraspController
from sdh_control.model import FingerGeometry, HandModel
from sdh_control.tactile import DISTAL_PAD
from sdh_control.trajectory import Hold, PalmTrajectory, PickAndPlacePath, Shake, synchronised_segment
from sim.builders import Item, build_product, rest_centre_height
from sim.friction import FrictionSwitch
from sim.sensors import PadSensors
from sim.config import ScenarioConfig
from sim.world import World, WorldConfig

__all__ = ["RunResult", "run_scenario", "PHASES"]

PHASES = ("settle", "close", "squeeze", "load", "excite", "transport", "hold")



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
    reanchors: int = 0
    stage_times_s: dict[str, float] = field(default_factory=dict)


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
        self.buf = np.full((n, len(self.FIELDS)), np.nan)
        self.spheres = np.full((n, n_spheres, 2), np.nan)
        self.n = 0

    def add(self, spheres: np.ndarray, row: tuple[float, ...]) -> None:
        """One row, the values in ``FIELDS`` order, and the sphere centres (n, 3) [m]."""
        i = self.n
        if i >= len(self.buf):
            self.buf = np.concatenate([self.buf, np.full_like(self.buf, np.nan)])
            self.spheres = np.concatenate([self.spheres, np.full_like(self.spheres, np.nan)])
        self.buf[i] = row
        self.spheres[i] = spheres[:, ::2]  # (x, z) of each sphere
        self.n += 1

    def result(self) -> dict[str, np.ndarray]:
        out = {k: self.buf[: self.n, j].copy() for j, k in enumerate(self.FIELDS)}
        out["spheres_xz"] = self.spheres[: self.n].copy()
        return out


def _grasp_pose(geom: FingerGeometry, radius: float) -> tuple[float, float]:
    """Proximal angle with the distal phalanx vertical touching a sphere of ``radius`` at
    its equator, and the distance along the distal phalanx at which it touches [m] (the
    thesis' d, or lower so the fingertip stays off the floor, within the pad)."""
    s = (geom.a - geom.e - radius) / geom.c
    theta = math.asin(max(-0.99, min(0.99, s)))
    d_contact = max(0.02628, geom.l2 - radius + 0.006)
    pad_end = geom.distal_pad_start + DISTAL_PAD.length_m
    return theta, min(d_contact, pad_end - 0.004)


def run_scenario(
    config: ScenarioConfig, *, world_config: WorldConfig | None = None, progress=None, time_stages: bool = False,
) -> RunResult:
    """Run one pick and place; never raises for a lost item or a diverging simulation.

    ``progress``, if given, is called with the simulated time every 1000 steps.
    ``time_stages`` accumulates the wall time of each stage of the loop (sense, friction,
    control, actuate, physics step, monitor, record) into ``RunResult.stage_times_s``.
    """
    wall0 = time.perf_counter()
    product = config.product
    radius = product.grip_radius_m
    model = HandModel()
    geom = model.geometry()
    theta_c, d_contact = _grasp_pose(geom, radius)
    theta_open = theta_c - 0.25
    finger_open = (theta_open, -theta_open, theta_open, -theta_open)
    wc = WorldConfig(dt_s=config.dt_s) if world_config is None else world_config
    rest_z = rest_centre_height(product)
    world = World(wc, carriage_start=(0.0, rest_z + 0.6), finger_start=finger_open)
    try:
        item = build_product(world, product, (0.0, rest_z))
        # before the scenario starts the item comes to rest in the box (a net sags, a ball
        # sinks into the floor by m g / k), with the hand far above; then the palm is placed
        # where the fingers close on the gripped body's centre (the approach is not simulated)
        fi = model.finger_idx
        for _ in range(max(1, int(round(config.presettle_s / config.dt_s)))):
            q, _v = world.gripper_joint_states()
            world.set_finger_torques(model.gravity(q)[fi])
            world.set_carriage((0.0, rest_z + 0.6), (0.0, 0.0))
            item.apply_internal_forces(world)
            world.step()
        centre = item.grip_centre(world)
        palm = (float(centre[0]), float(centre[2] + d_contact + geom.b + geom.c * math.cos(theta_c)))
        world.place_carriage(palm)
        world.reset_clock()
        return _run(config, world, item, model, palm, wall0, progress, time_stages)
    finally:
        world.close()


def _run(
    config: ScenarioConfig, world: World, item: Item, model: HandModel, palm_start: tuple[float, float],
    wall0: float, progress, time_stages: bool,
) -> RunResult:
    dt = config.dt_s
    radius = config.product.grip_radius_m
    sensors = PadSensors(world, item.radius_of)
    friction = FrictionSwitch(world, item.item_lateral, config.friction)
    ctl = GraspController(model, config.controller)
    phases: dict[str, float] = {"settle": 0.0}
    phase = "settle"
    t_phase = 0.0
    trajectory: PalmTrajectory | None = None
    lift_end = -1.0
    t_end = math.inf
    tug_end: float | None = None  # end of the tug in progress
    tugs, tug_slid = 0, 0.0
    lost_at = lost_reason = diverged_reason = None
    no_contact_since: list[float | None] = [None, None]
    n_est = int((config.sequence.settle_s + config.sequence.close_timeout_s + config.sequence.squeeze_s + 4.0 + config.sequence.hold_s) / dt / config.record_every) + 16
    radii = np.array([r for b in item.bodies for r in b.radii_m])
    rec = _Recorder(n_est, len(radii))
    geom = model.geometry()
    tip_drop = geom.b + geom.c + geom.l2
    step = 0
    next_start = -math.inf  # earliest start of a phase after the current one [s]
    clock = time.perf_counter if time_stages else float  # float() is 0.0: the cheapest no-op clock
    stages = dict.fromkeys(("sense", "friction", "control", "actuate", "step", "monitor", "record"), 0.0)
    while True:
        t = world.time_s
        c0 = clock()
        meas, contacts = sensors.measure()
        c1 = clock()
        friction.update(contacts, sensors.phalanx_states)
        c2 = clock()
        stages["sense"] += c1 - c0
        stages["friction"] += c2 - c1
        q = meas.q
        # --- phase sequencing
        if phase == "settle" and t >= config.sequence.settle_s:
            phase, t_phase, phases["close"] = "close", t, t
        elif (phase == "squeeze" and t - t_phase >= config.sequence.squeeze_s) or (tug_end is not None and t >= tug_end):
            if phase == "squeeze" and config.sequence.load_phase and config.sequence.load_tugs > 0:
                tug_end, tugs, tug_slid = t, 0, math.inf  # start tugging (below)
                phase, phases["load"] = "load", t
            if tug_end is not None and tug_slid > config.sequence.load_tug_slip_m and tugs < config.sequence.load_tugs:
                # the pads slid along the item during the last tug: it did not follow; tug
                # again (the pads slide back on the way down, so the adaptation stays on them)
                tug = Shake(palm_start, (0.0, 1.0), config.sequence.load_tug_accel_m_s2, config.sequence.load_tug_period_s, 1, t)
                trajectory = PalmTrajectory(phases=((t, tug),))
                tug_end, tugs, tug_slid = t + tug.duration, tugs + 1, 0.0
                lift_end, t_end = math.inf, math.inf
            else:
                tug_end = None
                trajectory, starts = _palm_plan(config, t, palm_start)
                lift_end = starts.pop("_lift_end", -1.0)
                t_end = trajectory.t_end
                if phase == "squeeze":
                    phase = next(iter(starts))
                    phases.update(starts)
                else:
                    starts.pop("load", None)
                    phases.update(starts)
            next_start = -math.inf  # the plan changed: look at the phase starts again
        elif trajectory is not None and t >= next_start:
            for name, start in phases.items():
                if PHASES.index(name) > PHASES.index(phase) and t >= start:
                    phase = name
            later = [st for name, st in phases.items() if PHASES.index(name) > PHASES.index(phase)]
            next_start = min(later, default=math.inf)
        if t >= t_end:
            break
        setpoint = trajectory.sample(t) if trajectory is not None else (palm_start, (0.0, 0.0), (0.0, 0.0))
        world.set_carriage(setpoint[0], setpoint[1])
        # --- the controller
        row_phase = phase  # the phase this step's output belongs to (the row is recorded with it)
        if phase == "settle":
            out = ctl.hold_open(meas)
        elif phase == "close":
            out, touching = ctl.close(meas)
            if touching and ctl.start_grasp(meas):
                phase, t_phase, phases["squeeze"] = "squeeze", t, t
            elif t - t_phase > config.sequence.close_timeout_s:
                lost_at, lost_reason = t, "fingers closed without feeling the item"
                break
        else:
            mode = "squeeze" if phase == "squeeze" else ("load" if phase == "load" else "move")
            true_pose = None
            if config.ground_truth_estimate:
                c = item.grip_centre(world)
                true_pose = np.array([c[0], c[2]])
            try:
                out = ctl.grasp(
                    meas, setpoint, mode, ramp=(t - t_phase) / (0.5 * config.sequence.squeeze_s),
                    probing=t < lift_end, true_pose=true_pose,
                )
            except (ValueError, ArithmeticError) as exc:  # LinAlgError is a ValueError
                diverged_reason = f"controller failed at t = {t:.4f} s: {exc}"
                break
        tau = out.tau_nm
        if tug_end is not None:
            tug_slid += 0.5 * (abs(out.slip_filtered[0]) + abs(out.slip_filtered[1])) * dt
        c3 = clock()
        world.set_finger_torques(tau)
        item.apply_internal_forces(world)
        c4 = clock()
        stages["control"] += c3 - c2
        stages["actuate"] += c4 - c3
        # --- monitoring
        spheres = item.positions(world)  # every sphere; row 0 is the gripped one
        centre = spheres[0].tolist()
        pen = max((c.penetration_m for c in contacts), default=0.0)
        ql, tl = q.tolist(), tau.tolist()  # plain floats: cheaper to check and to record
        if not math.isfinite(sum(centre) + sum(tl) + sum(ql)):
            diverged_reason = f"non-finite state at t = {t:.4f} s"
            break
        if pen > 0.5 * radius:
            diverged_reason = f"penetration {pen * 1000:.1f} mm exceeds half the item radius at t = {t:.4f} s"
            break
        if phase not in ("settle", "close"):
            for f in (1, 2):
                if meas.finger_in_contact(f):
                    no_contact_since[f - 1] = None
                elif no_contact_since[f - 1] is None:
                    no_contact_since[f - 1] = t
            gone = [s for s in no_contact_since if s is not None and t - s >= config.sequence.loss_window_s]
            if gone:
                lost_at, lost_reason = min(gone), "a finger lost contact with the item"
                break
            if centre[2] < ql[1] - tip_drop:
                lost_at, lost_reason = t, "item dropped below the fingertips"
                break
        c5 = clock()
        stages["monitor"] += c5 - c4
        if step % config.record_every == 0:
            cf = _finger_contact_summary(contacts)
            est = out.estimate
            rec.add(spheres, (
                t, PHASES.index(row_phase), out.fn_ref_n, meas.grip_force_n,
                sum(c.normal_force_n for c in contacts), out.gqm,
                out.slip_raw[0], out.slip_raw[1], out.slip_filtered[0], out.slip_filtered[1],
                ql[0], ql[1], centre[0], centre[2],
                float(est.pose[0]) if est is not None else math.nan, float(est.pose[1]) if est is not None else math.nan,
                pen, tl[0], tl[1], tl[2], tl[3], float(sum(friction.kinetic.values())),
                ql[2], ql[3], ql[4], ql[5], out.mass_kg,
                *cf[0], *cf[1],
            ))
        c6 = clock()
        world.step()
        c7 = clock()
        stages["record"] += c6 - c5
        stages["step"] += c7 - c6
        step += 1
        if progress is not None and step % 1000 == 0:
            progress(world.time_s)
    diverged = diverged_reason is not None
    held = (not diverged) and lost_at is None and phase == "hold"
    series = rec.result()
    series["radii_m"] = radii
    return RunResult(
        config=config, held=held, lost_at_s=lost_at, lost_reason=lost_reason, diverged=diverged,
        diverged_reason=diverged_reason, phases=phases, series=series, sim_time_s=world.time_s,
        wall_time_s=time.perf_counter() - wall0, steps=step, reanchors=ctl.reanchors,
        stage_times_s=stages if time_stages else {},
    )


def _palm_plan(config: ScenarioConfig, t0: float, start: tuple[float, float]) -> tuple[PalmTrajectory, dict[str, float]]:
    """The palm's motion after the squeeze: [load lift] [shake] path hold, back to back;
    returns it and the start time of each phase."""
    segments = []
    starts: dict[str, float] = {}
    t = t0
    pos = start
    if config.sequence.load_phase:
        starts["load"] = t
        top = (start[0], start[1] + config.sequence.load_lift_m)
        lift = synchronised_segment(start, top, a_path=0.5, v_path=config.sequence.load_speed_m_s)
        segments.append((t, lift))
        t += lift.duration
        starts["_lift_end"] = t
        segments.append((t, Hold(top, config.sequence.load_hold_s)))  # let the grip settle
        t += config.sequence.load_hold_s
        pos = top
    path_t0 = t + (0.8 if config.sequence.excite else 0.0)
    path = PickAndPlacePath(x0=pos[0], z0=pos[1], t0=path_t0)
    if config.sequence.excite:
        segments.append((t, plan_excitation(path, t0=t)))
        starts["excite"] = t
    segments.append((path.t0, path))
    starts["transport"] = path.t0
    segments.append((path.t_end, Hold(path.end_pos, config.sequence.hold_s)))
    starts["hold"] = path.t_end
    return PalmTrajectory(phases=tuple(segments)), starts


def _finger_contact_summary(contacts) -> list[tuple[float, float, float, float]]:
    """Per finger: force-weighted contact point (x, z) and total contact force on the item
    (normal plus friction, world x, z) [m, N]; NaN without contact."""
    out = []
    for f in ("f1_", "f2_"):
        total = px = pz = fx = fz = 0.0
        for c in contacts:
            if c.phalanx.startswith(f):
                n, p, fr, fn = c.normal, c.point, c.friction_n, c.normal_force_n
                total += fn
                px += fn * p[0]
                pz += fn * p[2]
                fx -= fn * n[0] + fr[0]
                fz -= fn * n[2] + fr[2]
        if total <= 0:
            out.append((math.nan, math.nan, 0.0, 0.0))
        else:
            out.append((px / total, pz / total, fx, fz))
    return out
