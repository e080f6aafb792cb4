"""The upper level of bilevel problems: CMA-ES searches over cost parameters, their
checkpoints, and the executors that evaluate a generation's lower levels."""

from .executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor, TaskFailure, make_executor
from .search import (
    BOX,
    BilevelResult,
    Evaluation,
    GenerationInfo,
    Record,
    RestartPolicy,
    Search,
    SearchState,
    optimize,
)
from .store import CHECKPOINT, OUTPUT_FILES, CheckpointStore

__all__ = ["BOX", "CHECKPOINT", "OUTPUT_FILES", "BilevelResult", "CheckpointStore", "DaskExecutor", "Evaluation",
           "Executor", "GenerationInfo", "ProcessExecutor", "Record", "RestartPolicy", "Search", "SearchState",
           "SerialExecutor", "TaskFailure", "make_executor", "optimize"]
