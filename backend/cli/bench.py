"""``laseralign bench <what>``: speed and quality benchmarks, each against a baseline measured
in the same run. Progress goes to stderr; ``--json`` prints one clean JSON document."""

from __future__ import annotations

import json

from backend.cli.common import add_output_flags, progress


def _emit(args, result: dict) -> int:
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")
    return 0


def _sim(args) -> int:
    from backend.bench import sim

    return _emit(args, sim.run(seconds=args.seconds, repeats=args.repeats, batch_runs=args.batch_runs,
                               progress=progress(args)))


def _localize(args) -> int:
    from backend.bench import localize

    return _emit(args, localize.run(distance_m=args.distance_m, prior=args.prior, detector=args.detector,
                                    trials=args.trials, seed=args.seed, workers=args.workers,
                                    progress=progress(args)))


def _setup(args) -> int:
    from backend.bench import setup

    return _emit(args, setup.run(seeds=args.seeds, first_seed=args.first_seed, rows=args.rows, columns=args.columns,
                                 workers=args.workers, progress=progress(args)))


def _grid(args) -> int:
    from backend.bench import grid

    floors = tuple(f.strip() for f in args.floor.split(",") if f.strip())
    return _emit(args, grid.run(floors=floors, seeds=args.seeds, first_seed=args.first_seed, rows=args.rows,
                                columns=args.columns, workers=args.workers, progress=progress(args)))


def _controllers(args) -> int:
    from backend.bench import controllers

    try:
        seeds = tuple(int(v) for v in args.mc_seeds.split(","))
    except ValueError:
        raise ValueError(f"--mc-seeds must be comma-separated integers like 101,102; got {args.mc_seeds!r}") from None
    result = controllers.run(mc=args.mc, quick=args.quick, png=args.png or None, mc_seeds=seeds,
                             small_plants=args.small_plants, progress=progress(args))
    if args.json:
        return _emit(args, result)
    print(controllers.text_summary(result))
    return 0


def _feasibility(args) -> int:
    from backend.bench import feasibility

    return _emit(args, feasibility.run(trials=args.trials, cold_trials=args.cold_trials, seed=args.seed,
                                       progress=progress(args)))


def _api(args) -> int:
    from backend.bench import api

    return _emit(args, api.run(seconds=args.seconds, rate_hz=args.rate_hz, ws_clients=args.ws_clients,
                               e2e=not args.no_e2e, load=not args.no_load, repeats=args.repeats,
                               baseline=not args.no_baseline, baseline_root=args.baseline_root,
                               placement_error_mm=args.placement_error_mm, progress=progress(args)))


def _accuracy(args) -> int:
    from backend.bench import accuracy

    return _emit(args, accuracy.run(floor=args.floor, jobs=args.jobs, seed=args.seed, workers=args.workers,
                                    n_samples=args.mc_samples, placement_error_mm=args.placement_error_mm,
                                    progress=progress(args), breakdown=args.breakdown, stored_u=args.stored_u))


def _live(args) -> int:
    from backend.bench import live

    return _emit(args, live.run(detectors=args.detectors, detector=args.detector, distance_m=args.distance_m,
                                cases=args.cases, first_seed=args.first_seed, duration_s=args.duration_s,
                                revisits=args.revisits, plant_spread=args.plant_spread, workers=args.workers,
                                progress=progress(args)))


def register(sub) -> None:
    p = sub.add_parser("bench", help="run a benchmark")
    bsub = p.add_subparsers(dest="what", required=True)
    s = bsub.add_parser("sim", help="simulator speed against python-control forced_response")
    s.add_argument("--seconds", type=float, default=10.0)
    s.add_argument("--repeats", type=int, default=5)
    s.add_argument("--batch-runs", type=int, default=64)
    add_output_flags(s)
    s.set_defaults(func=_sim)
    lo = bsub.add_parser("localize", help="find, centre and range the detector in the simulated world")
    lo.add_argument("--distance-m", type=float, default=40.0)
    lo.add_argument("--prior", choices=("grid", "none"), default="grid")
    lo.add_argument("--detector", choices=("thesis", "fast"), default="thesis")
    lo.add_argument("--trials", type=int, default=200)
    lo.add_argument("--seed", type=int, default=0)
    lo.add_argument("--workers", type=int, default=1, help="worker processes for the trials")
    add_output_flags(lo)
    lo.set_defaults(func=_localize)
    su = bsub.add_parser("setup", help="grid jobs from a rough transmitter setup (+-15 deg, +-300 mm) vs a known pose")
    su.add_argument("--seeds", type=int, default=50, help="cases (one seed each)")
    su.add_argument("--first-seed", type=int, default=1000, help="first seed; 0-9 were used for tuning")
    su.add_argument("--rows", type=int, default=8)
    su.add_argument("--columns", type=int, default=5)
    su.add_argument("--workers", type=int, default=1, help="worker processes for the cases")
    add_output_flags(su)
    su.set_defaults(func=_setup)
    gr = bsub.add_parser("grid", help="machine time of a 40-point grid job by phase, fast path vs the baseline")
    gr.add_argument("--floor", default="clean,workshop", help="floor presets, comma-separated (clean,workshop,factory)")
    gr.add_argument("--seeds", type=int, default=6, help="cases (one seed each) per preset")
    gr.add_argument("--first-seed", type=int, default=3000, help="first seed; 0-4 and 2000-2003 were used for tuning")
    gr.add_argument("--rows", type=int, default=8)
    gr.add_argument("--columns", type=int, default=5)
    gr.add_argument("--workers", type=int, default=1, help="worker processes for the cases")
    add_output_flags(gr)
    gr.set_defaults(func=_grid)
    c = bsub.add_parser("controllers", help="thesis step-response tables and our controller on the reference rig")
    c.add_argument("--mc", type=int, default=200, help="Monte Carlo plants for the best controller (0: none)")
    c.add_argument("--mc-seeds", default="101", help="Monte Carlo seeds, comma-separated, --mc plants each "
                   "(default 101; seed 0 was used for tuning)")
    c.add_argument("--small-plants", type=int, default=20,
                   help="perturbed plants for the small-step table (from the first --mc-seeds seed)")
    c.add_argument("--quick", action="store_true", help="shorter runs, at most 20 Monte Carlo plants")
    c.add_argument("--png", default="bench-controllers.png", help="step-response figure ('' for none)")
    add_output_flags(c)
    c.set_defaults(func=_controllers)
    f = bsub.add_parser("feasibility", help="the localization feasibility model against the full simulation")
    f.add_argument("--trials", type=int, default=5, help="simulated trials per grid-prior cell (default 5)")
    f.add_argument("--cold-trials", type=int, default=16, help="simulated trials per cold-search cell (default 16)")
    f.add_argument("--seed", type=int, default=5)
    add_output_flags(f)
    f.set_defaults(func=_feasibility)
    ac = bsub.add_parser("accuracy", help="unattended grid jobs on a simulated floor: does U cover the error?")
    ac.add_argument("--floor", choices=("clean", "workshop", "factory"), default="factory")
    ac.add_argument("--jobs", type=int, default=50)
    ac.add_argument("--seed", type=int, default=2026, help="job j uses seed * 100000 + j (tuning used --seed 1)")
    ac.add_argument("--workers", type=int, default=1, help="worker processes for the jobs")
    ac.add_argument("--placement-error-mm", type=float, default=5.0,
                    help="the simulated operator's placement tolerance (uniform in a disc)")
    ac.add_argument("--mc-samples", type=int, default=1000, help="Monte Carlo draws per flatness uncertainty")
    ac.add_argument("--breakdown", action="store_true",
                    help="compare each budget term with the simulated truth (truth_vs_budget in the output)")
    ac.add_argument("--stored-u", action="store_true",
                    help="also the same jobs' results without their final wander evidence: each window's u as "
                         "stored, one normal per point (stored_u in the output; the code before the fifth session)")
    add_output_flags(ac)
    ac.set_defaults(func=_accuracy)
    li = bsub.add_parser("live", help="live levelling: cycle time over N detectors, revisit time of a known one")
    li.add_argument("--detectors", type=int, default=4, help="feet of the machine, one detector each (3..8)")
    li.add_argument("--detector", choices=("thesis", "fast"), default="thesis")
    li.add_argument("--distance-m", type=float, default=6.0, help="distance of the machine's centre (+-10 %%)")
    li.add_argument("--cases", type=int, default=20, help="cases (one seed each)")
    li.add_argument("--first-seed", type=int, default=100, help="first seed; 0-2 were used for tuning")
    li.add_argument("--duration-s", type=float, default=20.0, help="cycling time per case (simulated)")
    li.add_argument("--revisits", type=int, default=5, help="revisits of detector 0 per case, after the job")
    li.add_argument("--plant-spread", type=float, default=0.2, help="drive parameters within +- this of nominal")
    li.add_argument("--workers", type=int, default=1, help="worker processes for the cases")
    add_output_flags(li)
    li.set_defaults(func=_live)
    a = bsub.add_parser("api", help="service p99 under load, telemetry fan-out, end-to-end flatness in sim")
    a.add_argument("--seconds", type=float, default=10.0, help="length of each load phase")
    a.add_argument("--rate-hz", type=float, default=100.0)
    a.add_argument("--ws-clients", type=int, default=5)
    a.add_argument("--no-e2e", action="store_true", help="skip the 5 x 5 grid end-to-end run")
    a.add_argument("--no-load", action="store_true", help="skip the load and WebSocket phases")
    a.add_argument("--repeats", type=int, default=3, help="service starts per configuration (interleaved)")
    a.add_argument("--no-baseline", action="store_true",
                   help="skip the in-process simulator baseline (the configuration before the sim process)")
    a.add_argument("--baseline-root", default=None, metavar="DIR",
                   help="baseline: the service of another checkout (e.g. the code before a change), default device")
    a.add_argument("--placement-error-mm", type=float, default=5.0,
                   help="simulated operator's placement error in the end-to-end run")
    add_output_flags(a)
    a.set_defaults(func=_api)
