"""Design studies: study files, planning, the NLopt driver, the task lifecycle, executors, the SQLite store,
Pareto sets.

    from vtvl.study import Store, create_study, run_study, LocalExecutor
    store = Store("studies.db")
    sid, rs = create_study(store, "jobs/studies/codesign.json")
    with LocalExecutor() as ex:
        summary = run_study(store, sid, ex, on_progress=print)
"""
from vtvl.study.executors import DaskExecutor, InlineExecutor, LocalExecutor, make_executor
from vtvl.study.model import ResolvedStudy, Study, StudyFileError, load_study
from vtvl.study.pareto import hypervolume, non_dominated
from vtvl.study.export import export_design, select_point
from vtvl.study.plan import code_version, create_study, plan_tasks
from vtvl.study.runner import run_study, run_task, study_summary
from vtvl.study.tables import pareto_frame
from vtvl.study.store import Store

__all__ = ["DaskExecutor", "InlineExecutor", "LocalExecutor", "make_executor", "ResolvedStudy", "Study",
           "StudyFileError", "load_study", "hypervolume", "non_dominated", "code_version", "create_study",
           "export_design", "pareto_frame", "plan_tasks", "run_study", "run_task", "select_point", "study_summary",
           "Store"]
