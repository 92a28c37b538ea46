"""Execute a plan directly on the simulated world, as fast as possible (tests, benchmarks, Monte Carlo).

One of the two plan executors (same messages, same answers): this one on the world itself,
``backend.devices.executor.DeviceExecutor`` over the device drivers and the wire protocol. The
job runner (``backend.jobs.runner.JobRunner``) runs jobs and hands their device messages to an
executor. Time advances only inside Wait/WaitFor, in 2 ms periods, so a plan's wall-clock cost is
the simulation's.
"""

from __future__ import annotations

from collections.abc import Generator

from backend.plans import messages as m
from sim.params import CONTROL_PERIOD_S
from sim.world import World


def _arrivals(world: World, dt_s: float) -> m.Arrivals:
    out = world.advance(dt_s)
    return m.Arrivals(t_s=world.tx.t_s, telemetry=out.telemetry, notices=out.notices, events=out.events,
                      readings=out.readings)


def _wait_for(world: World, msg: m.WaitFor, chunk_s: float) -> m.Arrivals:
    acc = m.Arrivals(t_s=world.tx.t_s)
    t_end = world.tx.t_s + msg.timeout_s
    while world.tx.t_s < t_end - 1e-12:
        step = min(chunk_s, t_end - world.tx.t_s)
        got = _arrivals(world, max(step, CONTROL_PERIOD_S))
        acc.extend(got)
        hit = next((x for x in got.notices + got.events if m.matches(msg, x)), None)
        if hit is not None:
            acc.matched = hit
            break
    return acc


def execute(world: World, msg, chunk_s: float = 0.01):
    """Carry out one plan message on the world; returns the plan's answer."""
    tx = world.tx
    if isinstance(msg, m.MoveTo):
        tx.move_to(msg.theta_rad)
    elif isinstance(msg, m.Sweep):
        tx.sweep(msg.omega_rad_s, msg.end_rad)
    elif isinstance(msg, m.Stop):
        tx.stop()
    elif isinstance(msg, m.EStop):
        tx.e_stop()
    elif isinstance(msg, m.Laser):
        tx.set_laser(msg.on)
    elif isinstance(msg, m.SetController):
        tx.set_controller(msg.name, **msg.gains)
    elif isinstance(msg, m.Wait):
        return _arrivals(world, msg.dt_s)
    elif isinstance(msg, m.WaitFor):
        return _wait_for(world, msg, chunk_s)
    elif isinstance(msg, m.Now):
        return tx.t_s
    elif isinstance(msg, m.Checkpoint):
        return None
    else:
        raise TypeError(f"unknown plan message {msg!r}")
    return None


def run_plan(world: World, plan: Generator, chunk_s: float = 0.01):
    """Drive ``plan`` to completion on ``world``; returns the plan's return value. The safe
    state (motor stopped, laser off) is reached whatever happens."""
    answer = None
    try:
        while True:
            msg = plan.send(answer)
            answer = execute(world, msg, chunk_s)
    except StopIteration as stop:
        return stop.value
    finally:
        plan.close()
        if world.tx.mode != "e_stop":
            world.tx.set_laser(False)
            world.tx.stop()
