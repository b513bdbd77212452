"""Gain tuning with Optuna: ``python -m quadmj.tune FILE --out DIR [--jobs N | --ray [ADDRESS]]``.

The command and the import path; the code is :mod:`quadmj.experiments.tune` (the tune file, the
study, the objective) and :mod:`quadmj.experiments.tune_report` (the outputs). See
docs/tuning.md.
"""

from __future__ import annotations

from quadmj.experiments.tune import (
    TEST_SEED_OFFSET,
    Objective,
    Param,
    TuneResult,
    TuneSpec,
    aggregate,
    gains_mapping,
    load_tune,
    run_tune,
    run_value,
    tune_from_dict,
)
from quadmj.experiments.tune_cli import build_parser, main

__all__ = [
    "TEST_SEED_OFFSET",
    "Objective",
    "Param",
    "TuneResult",
    "TuneSpec",
    "aggregate",
    "build_parser",
    "gains_mapping",
    "load_tune",
    "main",
    "run_tune",
    "run_value",
    "tune_from_dict",
]

if __name__ == "__main__":
    raise SystemExit(main())
