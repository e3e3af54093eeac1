"""The pick-and-place scenario: the simulator's loop around the library's pick sequence.

The phases (settle, close, squeeze, load, [excite], transport, then steady, lower, release, open,
retreat, or hold without placing; thesis 5-6, 6, 7-2; SPEC section 7) are :class:`sdh_control.sequencer.PickSequence`'s, as a real SDH driver would run
them; each phase's start time is in the result. This module adds what only a simulator has:

- the world: the item comes to rest in the pick box, and the palm is placed at the library's
  grasp pose around it (the approach is not simulated: the item's true centre stands in for
  a vision system's);
- per control tick (one physics step): pybullet -> :class:`sim.physics.sensors.PadSensors` ->
  :class:`~sdh_control.measurement.Measurement` -> ``PickSequence.step`` (which calls the
  :class:`~sdh_control.grasp_controller.GraspController`, pure ``sdh_control``) -> finger
  torques and the palm set-point -> pybullet; the static/kinetic friction switch
  (:mod:`sim.physics.friction`) and the net's links (:meth:`sim.physics.builders.Item.apply_internal_forces`);
- monitoring (:mod:`sim.run.monitor`): a diverging simulation (NaN, penetration beyond half the
  radius, the item through the box floor, a sensing or controller step raising on a bad state) is stopped and reported as diverged; besides the sequence's own loss detection (a
  finger without pad contact for ``loss_window_s``), the item below the fingertips (ground
  truth) counts as lost, reported at once with its time (until the release lets it go);
- the placing's truth: the normal force between the item and the place box floor (pybullet's
  contact points between the item's bodies and that box body's floor link, 0), recorded
  every tick as ``floor_fn``, never passed to the controller;
- the time series (:mod:`sim.run.recorder`).

With a sensor model that is not ideal (``ScenarioConfig.sensor``) the pads report through
:class:`sim.physics.tactile_frames.TactileSystem` (frames at their own rate, late, quantised,
noisy), its noise generator seeded from the run key and ``sensor.noise_seed`` (deterministic).

With ``ScenarioConfig.ground_truth_estimate`` the simulator's true centre of the gripped sphere
is fed back to the controller as an external position measurement
(``GraspController.grasp(external_position=...)``), for comparison runs.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from sdh_control.grasp_controller import GraspController
from sdh_control.grasp_pose import APPROACH_OPENING_RAD, grasp_pose
from sdh_control.memory import ProductMemory, start_config
from sdh_control.model import HandModel
from sdh_control.sequencer import GRASPED_PHASES, PHASES, PLACING_PHASES, Phase, PickSequence, Status
from sim.config.run_config import run_key
from sim.config.scenario_config import ScenarioConfig
from sim.physics.builders import Item, build_product, rest_centre_height
from sim.physics.friction import FrictionSwitch
from sim.physics.sensors import PAD_GEOMETRY, PadSensors
from sim.physics.tactile_frames import TactileSystem
from sim.physics.world import World
from sim.physics.world_config import WorldConfig
from sim.run.monitor import LOST_BELOW_FINGERTIPS, GraspMonitor
from sim.run.recorder import Recorder

__all__ = ["RunResult", "run_scenario", "planned_sim_time_s"]

#: phases in which the item counts as held to the place location
_AT_PLACE = frozenset((Phase.HOLD, *(Phase(p) for p in PLACING_PHASES)))


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run: scalars and time series (see :mod:`sim.analysis.metrics`).

    ``touchdown_detected_s``: when the sequence felt the touch-down (None without one);
    ``place_reason``: why the placing ended without a release (``Status.NOT_PLACED``);
    ``place_box``: the place box's inner x range and floor height (x_min, x_max, floor_z) [m];
    ``memory``: what the pick learned for the next one (:class:`sdh_control.memory.ProductMemory`;
    None unless the item was held to the place).
    """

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
    touchdown_detected_s: float | None = None
    place_reason: str | None = None
    place_box: tuple[float, float, float] | None = None
    memory: ProductMemory | None = None


def planned_sim_time_s(config: ScenarioConfig) -> float:
    """About how long a run lasts in simulated time [s]: settle, the close timeout, the squeeze,
    4 s for the lift, transport and placing, and the hold (it sizes the time series and the
    pick's progress bar; a run may end earlier or a little later)."""
    seq = config.sequence
    return seq.settle_s + seq.close_timeout_s + seq.squeeze_s + 4.0 + seq.hold_s


def run_scenario(
    config: ScenarioConfig, *, world_config: WorldConfig | None = None, progress=None, time_stages: bool = False,
    memory: ProductMemory | None = None,
) -> RunResult:
    """Run one pick and place; never raises for a lost item or a diverging simulation.

    ``progress``, if given, is called with the simulated time every 1000 steps.
    ``time_stages`` accumulates the wall time of each stage of the loop (sense, friction,
    control, actuate, physics step, monitor, record) into ``RunResult.stage_times_s``.
    ``memory``: what an earlier pick of the same item learned; the controller starts from it
    (:func:`sdh_control.memory.start_config`, eq. M1) and ``RunResult.config`` is the
    configuration that ran.
    """
    wall0 = time.perf_counter()
    if memory is not None:
        config = dataclasses.replace(config, controller=start_config(config.controller, memory))
    product = config.product
    model = HandModel()
    pose = grasp_pose(model.geometry(), product.grip_radius_m)
    wc = WorldConfig(dt_s=config.dt_s) if world_config is None else world_config
    rest_z = rest_centre_height(product)
    world = World(wc, carriage_start=(0.0, rest_z + 0.6), finger_start=pose.finger_angles(APPROACH_OPENING_RAD))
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
        palm = pose.palm_xz((centre[0], centre[2]))
        world.place_carriage(palm)
        world.reset_clock()
        return _run(config, world, item, model, palm, wall0, progress, time_stages, memory)
    finally:
        world.close()


def _tactile_system(config: ScenarioConfig, start_s: float) -> TactileSystem | None:
    """The run's tactile system (None for the ideal sensor), its noise seeded from the run key."""
    if config.sensor.is_ideal:
        return None
    seed = np.random.SeedSequence([int(run_key(config), 16), config.sensor.noise_seed])
    return TactileSystem(config.sensor, tuple(PAD_GEOMETRY.values()), config.dt_s,
                         np.random.default_rng(seed), start_s)


def _run(
    config: ScenarioConfig, world: World, item: Item, model: HandModel, palm_start: tuple[float, float],
    wall0: float, progress, time_stages: bool, memory: ProductMemory | None = None,
) -> RunResult:
    seq_cfg = config.sequence
    sensors = PadSensors(world, item.radius_of, tactile=_tactile_system(config, world.time_s))
    friction = FrictionSwitch(world, item.item_lateral, config.friction)
    sequence = PickSequence(GraspController(model, config.controller), palm_start, seq_cfg, dt_s=config.dt_s)
    ground_truth = config.ground_truth_estimate
    lost_at = lost_reason = diverged_reason = None
    n_est = int(planned_sim_time_s(config) / config.dt_s / config.record_every) + 16
    radii = np.array([r for b in item.bodies for r in b.radii_m])
    monitor = GraspMonitor(config.product.grip_radius_m, model.geometry(), radii,
                           min(b.floor_z_m for b in world.boxes))
    rec = Recorder(n_est, len(radii))
    place_box_id = world.static_body_ids[1]
    item_ids = frozenset(item.body_ids)
    place_reason = None
    step = 0
    clock = time.perf_counter if time_stages else float  # float() is 0.0: the cheapest no-op clock
    stages = dict.fromkeys(("sense", "friction", "control", "actuate", "step", "monitor", "record"), 0.0)
    while True:
        t = world.time_s
        c0 = clock()
        stage = "sensing"
        try:  # a non-finite state makes the sensors' or the controller's checks raise: diverged
            meas, contacts, phalanx_states = sensors.measure()
            c1 = clock()
            friction.update(contacts, phalanx_states)
            c2 = clock()
            state = item.read_state(world)  # the simulator's truth, after the friction switch's own reads
            c2b = clock()
            spheres = state.positions  # every sphere; row 0 is the gripped one
            diverged_reason = monitor.through_floor(t, spheres)
            if diverged_reason is not None:
                break
            centre = spheres[0].tolist()
            stage = "controller"
            tick = sequence.step(meas, external_position=(centre[0], centre[2]) if ground_truth else None)
        except (ValueError, ArithmeticError) as exc:  # LinAlgError is a ValueError
            diverged_reason = f"{stage} failed at t = {t:.4f} s: {' '.join(str(exc).split())}"
            break
        stages["sense"] += (c1 - c0) + (c2b - c2)
        stages["friction"] += c2 - c1
        status = tick.status
        if status is Status.DONE:
            break
        if status is Status.NOT_PLACED:
            place_reason = tick.reason
            break
        if status is Status.NO_GRASP:
            lost_at, lost_reason = tick.lost_at_s, tick.reason
            break
        out = tick.output
        tau = out.tau_nm
        c3 = clock()
        world.set_carriage(tick.setpoint[0], tick.setpoint[1])
        world.set_finger_torques(tau)
        item.apply_internal_forces(world, state)
        c4 = clock()
        stages["control"] += c3 - c2b
        stages["actuate"] += c4 - c3
        # --- monitoring: the simulation's health first, then the sequence's and the truth's loss
        pen = max((c.penetration_m for c in contacts), default=0.0)
        ql, tl = meas.q.tolist(), tau.tolist()  # plain floats: cheaper to check and to record
        diverged_reason = monitor.divergence(t, centre, ql, tl, pen)
        if diverged_reason is not None:
            break
        if status is Status.LOST:
            lost_at, lost_reason = tick.lost_at_s, tick.reason
            break
        if (sequence.phase in GRASPED_PHASES or tick.phase in GRASPED_PHASES) and monitor.dropped(centre, ql):
            lost_at, lost_reason = t, LOST_BELOW_FINGERTIPS
            break
        c5 = clock()
        stages["monitor"] += c5 - c4
        if step % config.record_every == 0:
            floor_fn = world.normal_force(place_box_id, 0, item_ids)  # the place box's floor link
            rec.add_tick(t, PHASES.index(tick.phase.value), out, meas, contacts, spheres, centre, ql, tl, pen,
                         float(sum(friction.kinetic.values())), floor_fn)
        c6 = clock()
        world.step()
        c7 = clock()
        stages["record"] += c6 - c5
        stages["step"] += c7 - c6
        step += 1
        if progress is not None and step % 1000 == 0:
            progress(world.time_s)
    diverged = diverged_reason is not None
    held = (not diverged) and lost_at is None and sequence.phase in _AT_PLACE
    box = world.boxes[1]
    td = sequence.touchdown
    return RunResult(
        config=config, held=held, lost_at_s=lost_at, lost_reason=lost_reason, diverged=diverged,
        diverged_reason=diverged_reason, phases=sequence.phase_starts, series=rec.result(radii),
        sim_time_s=world.time_s, wall_time_s=time.perf_counter() - wall0, steps=step,
        reanchors=sequence.controller.reanchors, stage_times_s=stages if time_stages else {},
        touchdown_detected_s=None if td is None else td.detected_s, place_reason=place_reason,
        place_box=(box.centre_x_m - 0.5 * box.length_m, box.centre_x_m + 0.5 * box.length_m, box.floor_z_m),
        memory=ProductMemory.learn(sequence, memory) if held else None,
    )
