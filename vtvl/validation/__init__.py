"""The validation workflow (issue 8): measured logs, where model and data
disagree, the candidate effects, fits, reports, synthetic logs and the
section 4.1 identification tools. Formats: ../shared/docs/measured-data.md.

    from vtvl.validation import read_log, discrepancy, synth_log
    r = discrepancy("NAME.csv", out_dir="DIR")    # DIR/report.json, vehicle.updated.json, report.html
"""
from vtvl.validation.logs import LogFormatError, MeasuredLog, read_log, write_log
from vtvl.validation.effects import LIBRARY, candidates_for, within_tolerance
from vtvl.validation.workflow import discrepancy
from vtvl.validation.synth import synth_log

__all__ = ["LogFormatError", "MeasuredLog", "read_log", "write_log", "LIBRARY", "candidates_for",
           "within_tolerance", "discrepancy", "synth_log"]
