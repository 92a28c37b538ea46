"""bench api's loss count: a sample missing inside a client's stream is lost; a client that
subscribed later than the others is not (it misses samples no one lost)."""

import numpy as np

from backend.bench.latency import percentiles_ms, ws_summary

PERIOD_S = 0.002


def client(t0_s: float, t1_s: float, skip: tuple[int, ...] = ()) -> dict:
    t = np.round(np.arange(t0_s, t1_s, PERIOD_S), 6)
    t = np.delete(t, list(skip))
    return {"device_times": list(t), "host_times": list(t), "dropped": 0}


def test_a_late_subscriber_is_not_a_loss_but_a_missing_sample_is():
    assert ws_summary([client(0.0, 2.0), client(0.5, 2.0)])["ws_samples_lost"] == 0
    got = ws_summary([client(0.0, 2.0), client(0.0, 2.0, skip=(100, 101))])
    assert got["ws_samples_lost"] == 2 and got["ws_gaps_per_client"] == [0, 1]


def test_the_p99_interval_holds_the_estimate_and_the_true_value():
    rng = np.random.default_rng(0)
    runs = [rng.exponential(0.005, 1000) for _ in range(3)]  # latencies in s; true p99 = 5 ms * ln 100
    p99 = percentiles_ms(runs)["p99_ms"]
    lo, hi = p99["ci95"]
    assert lo <= p99["value"] <= hi
    assert lo <= 5.0 * np.log(100.0) <= hi
