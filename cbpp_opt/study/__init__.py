"""The study layer of ``cbpp compare``: configuration, runner, results store, protocol, report, plots."""

from .config import Study, load_study, make_study
from .runner import Run, execute, expand, instance_files, make_run, run_study
from .store import read_histories, read_instances, read_results

__all__ = ["Study", "Run", "make_run", "load_study", "make_study", "expand", "execute", "run_study",
           "read_results", "read_histories", "read_instances", "instance_files"]
