"""TorchRL's `TensorboardLogger`, able to continue a run whose tail must be dropped."""

from __future__ import annotations

from pathlib import Path

from torch.utils.tensorboard import SummaryWriter
from torchrl.record.loggers import TensorboardLogger


class ResumableTensorboardLogger(TensorboardLogger):
    """A `TensorboardLogger` writing to `path` whose `SummaryWriter` gets `purge_step`.

    TorchRL's logger builds its writer without `purge_step`; with it, TensorBoard's readers
    drop the events an interrupted run logged at or after that step, so a resumed curve has no
    duplicated points.
    """

    def __init__(self, path: str | Path, *, purge_step: int | None = None) -> None:
        self._purge_step = purge_step
        path = Path(path)
        super().__init__(exp_name=path.name, log_dir=str(path.parent))

    def _create_experiment(self) -> SummaryWriter:
        return SummaryWriter(
            log_dir=str(Path(self.log_dir) / self.exp_name), purge_step=self._purge_step
        )
