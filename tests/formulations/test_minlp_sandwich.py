"""The convex MINLP (CasADi + Bonmin) lies inside the certified MILP interval (CI)."""

from __future__ import annotations

import pytest

from formulations.minlp import solve_minlp
from formulations.solve import solve_stage_milp
from seamless.generate import generate_instance
from seamless.verify import verify


@pytest.mark.parametrize("k, m, seed", [(3, 1, 0), (3, 2, 1), (4, 2, 0)])
def test_minlp_inside_the_milp_sandwich(k, m, seed):
    inst = generate_instance(k, m, seed)
    milp = solve_stage_milp(inst, time_limit=30)
    minlp = solve_minlp(inst, time_limit=60)
    assert minlp.upper_bound is not None, minlp.notes
    T = milp.upper_bound
    assert milp.lower_bound - 1e-6 * T <= minlp.upper_bound <= milp.upper_bound + 1e-6 * T
    assert verify(inst, minlp.plan).feasible
