"""The check of the paper's printed closed forms against the general derivation
(``ssmm check-paper``; generated/paper_check.md).  One job per module:

- printed.py: the 21 formulas as printed, and the suspicious spots of the transcription
- config.py: the paper's assumptions as a model configuration, names, point sets
- circle.py: exact algebra on c6² + s6² = 1 (reduction, exact solve, zero test)
- closed_forms.py: the exact derivation of the 21 quantities (CRBA + RNEA)
- numeric.py: the same quantities on floats (ABA), random points, errors
- formula.py: the printed text parsed term by term, evaluated, printed back
- edits.py, search.py: candidate edits of a printed formula, the correction search
- diagnoses.py: verified statements for formulas no correction reproduces
- conventions.py: the arm-angle convention, scored over every candidate
- check.py: the run; report.py: generated/paper_check.{json,md} and the table
"""
from .check import apply_correction, corrections, run_check
from .config import ASSUMPTIONS, PAPER_MODEL
from .report import print_table, report_files

__all__ = ["ASSUMPTIONS", "PAPER_MODEL", "apply_correction", "corrections", "print_table",
           "report_files", "run_check"]
