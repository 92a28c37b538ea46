"""`bench setup` (issue 10): a rough pose against a known one, each case on its own seed; the same
answers on one process or a pool of two."""

from backend.bench.setup import run


def test_a_rough_setup_measures_every_point_and_the_engine_does_not_change_the_answer():
    one = run(seeds=2, first_seed=1000, rows=2, columns=2, workers=1)
    two = run(seeds=2, first_seed=1000, rows=2, columns=2, workers=2)
    assert one["all_measured_rate"] == 1.0 and one["baseline_all_measured_rate"] == 1.0
    assert one["fresh_seeds"] and one["points"] == 4
    # the rough job pays for its wide first search, and only for that
    assert one["mean_machine_time_rough_s"] > one["mean_machine_time_known_s"]
    assert one["extra_time_ratio_mean"] == two["extra_time_ratio_mean"]
    assert one["mean_machine_time_rough_s"] == two["mean_machine_time_rough_s"]
