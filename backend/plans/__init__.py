"""Plans: generators that yield device messages (bluesky style) and get results back.

A plan never touches a device or a clock itself; a runner executes its messages, on the
simulated world directly (``backend.plans.world_executor``, as fast as possible, for tests and
Monte Carlo) or on the real drivers through the job runner. The same plan code runs on both.
"""
