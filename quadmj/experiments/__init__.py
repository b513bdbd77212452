"""The experiment engine: many runs of quadmj, planned, executed, journaled and summarised.

A sweep flows one way through the modules, each with one job::

    spec       the sweep file -> a frozen Sweep (axes, seeds)           load_sweep, sweep_from_dict
    plan       a Sweep (or any list of cases) -> keyed RunSpecs         plan, plan_runs, run_key
    worker     one Task -> its record; a group of tasks -> records      execute, run_group
    executors  groups of tasks -> records (serial, local pool, Ray)     LocalPool, RayExecutor
    journal    the finished runs, append-only: a killed sweep resumes   Journal
    engine     runs + executor + journal -> records in plan order       execute_runs, execute_tasks
    tables     records -> the results table (Parquet, CSV)              table_rows, to_table
    statistics cells: Wilson interval, percentiles                      wilson, summarize
    summary    summary.md (and the bench's results.md/.json)            summary_markdown
    plots      heat maps, curves, scatter (and the bench's plots)       plot_summary
    pipeline   all of the above for one sweep; the bench's outputs      run_sweep, write_results
    bench      the benchmark matrix as a preset (a controller axis)     run_matrix, COLUMNS
    cli        python -m quadmj.sweep / quadmj.bench                    sweep_main, bench_main

For another driver (a tuner, a test plugin) the API is :func:`~.engine.execute_runs`::

    from quadmj.experiments.engine import execute_runs
    from quadmj.experiments.executors import make_executor
    from quadmj.experiments.plan import plan_runs

    runs = plan_runs([(scenario_file, ["plant.mass_scale=1.1", "seed=3"], {"mass": 1.1})])
    with make_executor(jobs=2, retries=2, run_timeout=60) as ex:   # or ray="auto"
        records = execute_runs(runs, out_dir, executor=ex, log=lambda r, rec: print(rec["status"]))

``records`` holds one record per run in plan order (:mod:`.records`); ``out_dir`` (or None: no
journal) keeps the finished runs, so a killed driver resumes. The executor stays open across
calls (warm workers) until the ``with`` ends. A run lost with its worker is run again up to
``retries`` times, then its record is an ``error`` with the reason, as is a run past
``run_timeout``.

``quadmj.sweep`` and ``quadmj.bench`` are the old import paths of all of it.
"""
