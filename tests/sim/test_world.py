"""Firmware twin and shared world: commands, modes, telemetry, detector events through the world."""

import math

import pytest

from sim.firmware import FirmwareError, TransmitterTwin
from sim.optics import Detector
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import Placement, World


class SimplePD:
    """A plain PD + breakaway feed-forward, enough to exercise the firmware's modes."""

    name = "test_pd"

    def __init__(self, kp=40.0, kd=1.5, ff_v=2.0):
        self.kp, self.kd, self.ff_v = kp, kd, ff_v
        self.prev = None

    def reset(self, theta_rad):
        self.prev = theta_rad

    def update(self, inp):
        e = inp.theta_ref_rad - inp.theta_rad
        w = (inp.theta_rad - self.prev) / 0.002
        self.prev = inp.theta_rad
        v = self.kp * e + self.kd * (inp.omega_ref_rad_s - w)
        if abs(e) > 2e-5:
            v += math.copysign(self.ff_v, e)
        return max(-6.0, min(6.0, v))


def make_tx(seed=0):
    return TransmitterTwin(plant=Plant(reference_rig(), seed=seed), controllers={"test_pd": SimplePD},
                           controller_name="test_pd")


def test_move_to_reaches_the_target_and_reports_move_done():
    tx = make_tx()
    tx.move_to(0.3)
    for _ in range(2000):
        tx.tick()
    _, notices = tx.drain()
    assert [n.kind for n in notices] == ["move_done"]
    assert tx.plant.theta_head_rad == pytest.approx(0.3, abs=2e-4)


def test_sweep_ends_at_its_end_angle_and_says_so():
    tx = make_tx()
    tx.sweep(0.5, 0.2)
    for _ in range(1500):
        tx.tick()
    _, notices = tx.drain()
    assert notices[0].kind == "sweep_done"
    assert tx.mode == "position"
    assert tx.theta_ref_rad == 0.2


def test_sweep_backwards_is_refused_with_a_clear_error():
    tx = make_tx()
    with pytest.raises(FirmwareError, match="behind the sweep direction"):
        tx.sweep(0.5, -0.2)


def test_e_stop_latches_zero_volts_and_laser_off_until_reset():
    tx = make_tx()
    tx.set_laser(True)
    tx.telemetry_on = True
    tx.move_to(1.0)
    for _ in range(50):
        tx.tick()
    tx.e_stop()
    for _ in range(10):
        tx.tick()
    tel, notices = tx.drain()
    assert tel[-1].voltage_v == 0.0 and not tx.laser_on
    assert notices[-1].detail == "e_stop"
    with pytest.raises(FirmwareError, match="emergency stop"):
        tx.move_to(0.0)
    tx.reset_fault()
    tx.move_to(0.0)
    assert tx.mode == "position"


def test_unknown_controller_is_named():
    tx = make_tx()
    with pytest.raises(FirmwareError, match="unknown controller 'mpc'"):
        tx.set_controller("mpc")


def test_world_delivers_entry_and_exit_after_the_latency():
    det = Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.0)
    world = World(make_tx(), detector_template=det)
    world.place_detector(Placement(x_mm=10000.0 * math.cos(0.1), y_mm=10000.0 * math.sin(0.1)))
    world.tx.set_laser(True)
    world.tx.sweep(0.02, 0.2)
    events = []
    for _ in range(60):
        events += world.advance(0.1).events
    kinds = [e.kind for e in events]
    assert kinds[:2] == ["entry", "exit"]
    assert events[0].t_arrival_s == pytest.approx(events[0].t_detector_s + det.total_latency_s)
    mid = 0.5 * (events[0].t_true_s + events[1].t_true_s)
    assert mid > 0


def test_world_sees_nothing_with_the_laser_off():
    world = World(make_tx(), detector_template=Detector(distance_m=5.0, bearing_rad=0.0))
    world.place_detector(Placement(x_mm=5000.0 * math.cos(0.05), y_mm=5000.0 * math.sin(0.05)))
    world.tx.sweep(0.05, 0.1)
    events = []
    for _ in range(40):
        events += world.advance(0.1).events
    assert events == []
