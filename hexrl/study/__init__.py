"""The paper's study: a hyper-parameter search, replications on fresh seeds, statistics,
figures and a report, run on Ray (a local Ray by default, a cluster by address).

- `spec`: study specs (`configs/study/*.yaml`): algorithms, search spaces, claims, budgets.
- `plan`: the sampled configs and the runs of each phase.
- `execute`: the driver loop; `run_task`: one run in a Ray worker; `state`: what a study keeps
  on disk and how a continued study checks it; `local_ray`: the local Ray and what a killed
  driver left of it; `recorder`: progress, `study.log` and sessions.
- `results`: the runs' logged values (`results.csv`); `stats`: medians, IQRs and tests
  (`stats.json`); `figures`: the paper's figures; `report`: `report.md`.
- `compare`: the statistics between groups of run directories, without a spec.
"""

from hexrl.study.execute import run_study
from hexrl.study.spec import StudySpec, load_spec
from hexrl.study.state import StudyError

__all__ = ["StudyError", "StudySpec", "load_spec", "run_study"]
