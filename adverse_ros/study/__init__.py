"""The paper study (``run_graph.py study paper``): every table and figure of Boloor et al.
reproduced by ordinary resumable campaigns in one folder.

``plan``: the campaigns and their budgets; ``manifest``: the study folder, resume checks,
claims and the worker loop; ``transfer``: top attacks re-run against the other driver;
``tables`` / ``findings`` / ``figures`` / ``results``: what the stores say, and the page.
"""
from .manifest import Study
from .plan import SECTIONS, Budgets, Spec, paper_plan

__all__ = ["Study", "SECTIONS", "Budgets", "Spec", "paper_plan"]
