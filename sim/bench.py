"""``python -m sim.bench``: how fast the closed loop is, against pybullet's own step.

Measured, in one process on one core unless stated, with several repetitions and medians:

- ``bare_step_us``: ``stepSimulation`` of the nominal-ball scene (gripper, ball, boxes) with
  the same bodies and contacts as the pick (timed inside the pick loop, stage ``step``);
- ``loop_step_us``: the whole closed loop per physics step (sensing with pad synthesis,
  friction switch, estimator, both controllers, actuation, monitoring, logging);
- ``overhead_ratio`` = loop / bare, and ``stages_us``: the per-stage breakdown;
- ``real_time_factor``: simulated / wall time of a whole pick, keyed ``product@rate_hz``, for
  the nominal ball, the pendulum and the full net with oranges at 1 kHz and 2 kHz (a run that
  cannot be built, e.g. a rate the net links' step check refuses, is reported with its reason);
- ``io_floor_us``: the pybullet I/O alone that one closed-loop step needs (joint states, pad
  and item link states, contact points, the two motor commands, sphere positions) on a gripped
  nominal ball, without any computation, and ``floor_ratio`` = (I/O + bare step) / bare step:
  the overhead ratio no Python loop over pybullet's API can beat;
- ``model_floor_us``: the Pinocchio calls (through ``HandModel``) one computed-torque tick
  needs in the same state: forward kinematics with velocities and Jacobians, the two contact
  frames' placements and Jacobians, their velocities and drifts, and the RNEA; and
  ``stack_floor_ratio`` = (I/O + model calls + step) / step in that state, and
  ``overhead_floor_ratio`` = (bare step + I/O + model calls) / bare step, in the terms of
  ``overhead_ratio``: the ratio a loop on pybullet's and Pinocchio's Python APIs cannot beat
  before any pad, estimator or controller arithmetic;
- ``beyond_step_us``: the loop's cost beyond the bare step split into the I/O floor, the
  Pinocchio calls and the rest (Python and compiled kernels), beside what the ratio target
  of 2.0 allows (one bare step): the measured costs that stand in the way of that target;
- ``sweep_runs_per_min``: a small sweep of nominal-ball picks with 1 and 2 worker processes;
- ``peak_rss_mb``: the peak resident memory of this process and of its workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import statistics
import sys
import time
from typing import Any, Sequence

from sim.batch.pool import run_batch
from sim.cli import interruptible
from sim.config.scenario_config import ScenarioConfig
from sim.loader import one_line

__all__ = ["main", "run", "measure_loop", "measure_io_floor", "measure_rtf", "measure_sweep", "beyond_step"]


def _pick(product: str, dt_s: float, time_stages: bool = False):
    from sim.config.run_config import resolve
    from sim.run.scenario import run_scenario

    return run_scenario(resolve({"product": product, "dt_s": dt_s}), time_stages=time_stages)


def measure_loop(repeats: int = 3) -> dict[str, Any]:
    """Bare step, loop step and the stage breakdown of nominal-ball picks at 2 kHz (medians)."""
    bare, loop, stages = [], [], []
    for _ in range(repeats):
        r = _pick("nominal_ball", ScenarioConfig.dt_s, time_stages=True)
        st = {k: v / r.steps * 1e6 for k, v in r.stage_times_s.items()}
        bare.append(st["step"])
        loop.append(sum(st.values()))
        stages.append(st)
    med = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
    return {
        "bare_step_us": statistics.median(bare),
        "loop_step_us": statistics.median(loop),
        "overhead_ratio": statistics.median(l / b for l, b in zip(loop, bare)),
        "stages_us": med,
    }


def measure_io_floor(repeats: int = 3, steps: int = 2000) -> dict[str, float]:
    """Cost of the per-step pybullet I/O of the closed loop, with no computation, on a gripped
    nominal ball (the fingers held closed on it by pybullet's own position motors), of the
    Pinocchio calls a computed-torque tick makes in that state, and of the bare step in the
    same state (medians of ``repeats`` blocks of ``steps``)."""

    import numpy as np
    import pybullet as pb

    from sdh_control.grasp_pose import grasp_pose
    from sdh_control.model import HandModel, PadPoint
    from sim.physics.builders import build_product, rest_centre_height
    from sim.physics.products import get_product
    from sim.physics.sensors import PadSensors
    from sim.physics.world import World

    ball = get_product("nominal_ball")
    touching = grasp_pose(HandModel().geometry(), ball.grip_radius_m)
    pose = dataclasses.replace(touching, proximal_rad=touching.proximal_rad + 0.02)  # the pads press in
    theta = pose.proximal_rad
    z = rest_centre_height(ball)
    palm = pose.palm_xz((0.0, z))
    world = World(carriage_start=palm, finger_start=pose.finger_angles())
    try:
        item = build_product(world, ball, (0.0, z))
        cid, gid = world.cid, world.gripper.body_id
        pb.setJointMotorControlArray(
            gid, world.finger_joints, pb.POSITION_CONTROL, targetPositions=[theta, -theta, theta, -theta],
            forces=[2.0] * 4, physicsClientId=cid,
        )
        for _ in range(400):
            world.step()
        pads = list(PadSensors(world, item.radius_of)._pad_links)
        body = item.bodies[0]
        links = list(body.shape_links)
        joints, cj = world.all_joints, world.carriage_joints
        n_contacts = len(pb.getContactPoints(bodyA=gid, physicsClientId=cid))

        fj = world.finger_joints
        hold = [0.0] * 4  # the position motors keep the grip; the call costs the same

        def io() -> None:
            pb.getJointStates(gid, joints, physicsClientId=cid)
            pb.getLinkStates(gid, pads, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=cid)
            pb.getContactPoints(bodyA=gid, physicsClientId=cid)
            pb.getLinkStates(body.body_id, links, computeLinkVelocity=1, physicsClientId=cid)
            pb.setJointMotorControlArray(
                gid, cj, pb.POSITION_CONTROL, targetPositions=list(palm), targetVelocities=[0.0, 0.0],
                forces=[5000.0] * 2, positionGains=[0.2, 0.2], velocityGains=[1.0, 1.0], physicsClientId=cid,
            )
            pb.setJointMotorControlArray(gid, fj, pb.TORQUE_CONTROL, forces=hold, physicsClientId=cid)
            world.sphere_positions_of(item.bodies)

        def step() -> None:
            pb.stepSimulation(physicsClientId=cid)

        hand = HandModel()
        q, v = world.gripper_joint_states()
        points = (PadPoint("f1_distal_pad", 0.01), PadPoint("f2_distal_pad", 0.01))
        frames = tuple(p.pad for p in points)
        qdd = np.zeros(hand.nv)

        def model_calls() -> None:
            hand.update(q, v)  # forward kinematics with v and zero acceleration, Jacobians
            hand.contact_frame_data(points)  # pad placements, phalanx Jacobians
            hand.parent_frame_motions(frames)  # phalanx velocities and drifts
            hand.rnea(q, v, qdd)

        out: dict[str, float] = {}
        for name, fn in (("io", io), ("model", model_calls), ("step", step)):
            blocks = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for _ in range(steps):
                    fn()
                blocks.append((time.perf_counter() - t0) / steps * 1e6)
            out[name] = statistics.median(blocks)
    finally:
        world.close()
    return {
        "io_floor_us": out["io"],
        "io_floor_step_us": out["step"],
        "floor_ratio": (out["io"] + out["step"]) / out["step"],
        "io_floor_contacts": float(n_contacts),
        "model_floor_us": out["model"],
        "stack_floor_ratio": (out["io"] + out["model"] + out["step"]) / out["step"],
    }


def measure_rtf(products: Sequence[str], rates_hz: Sequence[int], repeats: int = 2) -> dict[str, Any]:
    """Real-time factor of whole picks, keyed ``product@rate``; failures keep their reason."""
    out: dict[str, Any] = {}
    for product in products:
        for rate in rates_hz:
            key = f"{product}@{rate}"
            try:
                vals = []
                for _ in range(repeats):
                    r = _pick(product, 1.0 / rate)
                    vals.append(r.sim_time_s / r.wall_time_s)
                out[key] = statistics.median(vals)
            except ValueError as exc:
                out[key] = {"error": one_line(exc)}
    return out


def _sweep_job(seed: int) -> float:
    r = _pick("nominal_ball", ScenarioConfig.dt_s)
    return r.sim_time_s


def measure_sweep(workers: Sequence[int], runs: int = 4) -> dict[str, float]:
    """Runs per minute of a small sweep of nominal-ball picks with each worker count."""
    out: dict[str, float] = {}
    for n in workers:
        t0 = time.perf_counter()
        run_batch(_sweep_job, range(runs), lambda i, r: None, workers=n)
        out[str(n)] = runs / ((time.perf_counter() - t0) / 60.0)
    return out


def beyond_step(res: dict[str, Any]) -> dict[str, float]:
    """What the loop spends per step beyond the bare step [us], in measured parts: the
    pybullet I/O floor, the Pinocchio calls of a computed-torque tick (both timed on a gripped
    ball) and the rest (Python between the calls and the compiled kernels: what speed work can
    still remove); ``allowed`` is what the overhead-ratio target of 2.0 leaves (one bare step)."""
    io, model = res["io_floor_us"], res["model_floor_us"]
    beyond = res["loop_step_us"] - res["bare_step_us"]
    return {"pybullet_io": io, "pinocchio": model, "rest": beyond - io - model, "allowed": res["bare_step_us"]}


def _peak_rss_mb() -> dict[str, float]:
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"self": self_kb / 1024.0, "children": child_kb / 1024.0}


def run(*, repeats: int = 3, quick: bool = False, progress=None) -> dict[str, Any]:
    """All benchmark figures as a dict (``quick``: one repetition, fewer cases, for smoke tests)."""
    def note(msg: str) -> None:
        if progress is not None:
            progress(msg)

    reps = 1 if quick else repeats
    note("closed loop vs bare step")
    res: dict[str, Any] = measure_loop(reps)
    note("pybullet I/O floor")
    res.update(measure_io_floor(reps, steps=500 if quick else 2000))
    bare = res["bare_step_us"]
    res["overhead_floor_ratio"] = (bare + res["io_floor_us"] + res["model_floor_us"]) / bare
    res["beyond_step_us"] = beyond_step(res)
    note("real-time factors")
    products = ("nominal_ball",) if quick else ("nominal_ball", "pendulum", "net_with_oranges")
    rates = (2000,) if quick else (1000, 2000)
    res["real_time_factor"] = measure_rtf(products, rates, repeats=1 if quick else 2)
    note("sweep throughput")
    res["sweep_runs_per_min"] = measure_sweep((1,) if quick else (1, 2), runs=2 if quick else 4)
    rss = _peak_rss_mb()
    res["peak_rss_mb"] = max(rss.values())
    res["peak_rss_mb_by_process"] = rss
    res["machine"] = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }
    res["targets"] = {
        "overhead_ratio_max": 2.0,
        "nominal_ball@2000_min": 5.0,
        "net_with_oranges@1000_min": 2.0,
        "e1_seconds_max": 35.0,
    }
    return res


def _summary(res: dict[str, Any]) -> str:
    lines = [
        f"bare step        {res['bare_step_us']:8.1f} us   (pybullet stepSimulation, nominal-ball scene)",
        f"closed loop      {res['loop_step_us']:8.1f} us   per physics step, overhead ratio {res['overhead_ratio']:.2f}"
        " (target <= 2.0)",
        "stages           " + ", ".join(f"{k} {v:.1f}" for k, v in res["stages_us"].items()) + " us",
        f"pybullet I/O     {res['io_floor_us']:8.1f} us   per step without computation "
        f"({res['io_floor_contacts']:.0f} contacts), floor ratio {res['floor_ratio']:.2f}",
        f"Pinocchio calls  {res['model_floor_us']:8.1f} us   per computed-torque tick; with the I/O, "
        f"floor ratio {res['stack_floor_ratio']:.2f} (against the bare step above: {res['overhead_floor_ratio']:.2f})",
    ]
    b = res["beyond_step_us"]
    lines.append(f"beyond the step {b['pybullet_io'] + b['pinocchio'] + b['rest']:8.1f} us   pybullet I/O {b['pybullet_io']:.1f}, "
                 f"Pinocchio {b['pinocchio']:.1f}, Python and kernels {b['rest']:.1f} (ratio 2.0 allows {b['allowed']:.1f})")
    for key, val in res["real_time_factor"].items():
        txt = f"{val:.2f}x real time" if isinstance(val, float) else f"not run: {val['error']}"
        lines.append(f"RTF {key:22s} {txt}")
    for n, rpm in res["sweep_runs_per_min"].items():
        lines.append(f"sweep, {n} worker(s)  {rpm:.1f} runs/min")
    lines.append(f"peak RSS         {res['peak_rss_mb']:.0f} MB")
    return "\n".join(lines)


@interruptible
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.bench", description=__doc__.splitlines()[0])
    p.add_argument("--json", metavar="PATH|-", help="write the figures as JSON ('-' for stdout)")
    p.add_argument("--repeats", type=int, default=3, help="repetitions for the medians (default 3)")
    p.add_argument("--quick", action="store_true", help="one repetition, fewer cases (smoke test)")
    args = p.parse_args(argv)
    if args.repeats < 1:
        print("error: --repeats must be at least 1", file=sys.stderr)
        return 2
    res = run(repeats=args.repeats, quick=args.quick,
              progress=lambda m: print(f"... {m}", file=sys.stderr, flush=True))
    if args.json:
        text = json.dumps(res, indent=2, sort_keys=True)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as fh:
                fh.write(text + "\n")
    if args.json != "-":
        print(_summary(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
