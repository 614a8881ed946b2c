"""The paper's study: a hyper-parameter search, replications on fresh seeds, statistics,
figures and a report, run on Ray (a local Ray by default, a cluster by address).

- `spec`: study specs (`configs/study/*.yaml`): algorithms, search spaces, claims, budgets.
- `plan`: the sampled configs and the runs of each phase.
- `execute`: the driver and the Ray tasks; a killed study continues where it stopped.
- `results`: the runs' logged values (`results.csv`); `stats`: medians, IQRs and tests
  (`stats.json`); `figures`: the paper's figures; `report`: `report.md`.
- `compare`: the statistics between groups of run directories, without a spec.
"""

from hexrl.study.execute import StudyError, run_study
from hexrl.study.spec import StudySpec, load_spec

__all__ = ["StudyError", "StudySpec", "load_spec", "run_study"]
