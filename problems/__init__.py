"""Registered robust-control problems from the literature, one module per problem (citation in each).

``register_all`` is the ``mu_opt.problems`` entry point: it registers every bundled problem with
``mu_opt.problem.register_problem``. Problems are built lazily (the factory runs on ``get_problem``). The
COMPleib collection is a problem family: ``get_problem("compleib:AC1")`` builds one by name, unlisted.
"""

__all__ = ["register_all"]


def register_all() -> None:
    """Register the bundled problems (called by ``mu_opt.problem`` through the entry point)."""
    from mu_opt.problem import register_problem, register_problem_family

    from . import skogestad_distillation, three_rrr_paper

    register_problem("three_rrr_paper", three_rrr_paper.build)
    register_problem("skogestad_distillation", skogestad_distillation.build)
    from . import three_rrr_physical

    register_problem("three_rrr_physical", three_rrr_physical.build)
    from .compleib import compleib_problem

    register_problem_family("compleib", compleib_problem)
