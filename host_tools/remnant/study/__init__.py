"""The paper's Monte Carlo study of the update laws (``remnant paper``).

:mod:`remnant.study.montecarlo` sets up the plant and runs every law on every target;
:mod:`remnant.study.plots` draws the histogram and the transient of sample 1;
:mod:`remnant.study.report` prints the table and writes the JSON.
"""
from remnant.study.montecarlo import (
    ITERATION_DEFINITION,
    LawSpec,
    StudyConfig,
    StudyResult,
    build_plant,
    law_specs,
    load_weights,
    run_study,
)

__all__ = [
    "ITERATION_DEFINITION",
    "LawSpec",
    "StudyConfig",
    "StudyResult",
    "build_plant",
    "law_specs",
    "load_weights",
    "run_study",
]
