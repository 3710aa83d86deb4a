"""HiGHS's thread count may change within one process (seamless.highs)."""

from formulations.solve import solve_stage_milp
from seamless.generate import generate_instance


def test_thread_count_changes_between_solves():
    inst = generate_instance(3, 1, 0)
    statuses = []
    for threads in (None, 1, 2, 1, None):
        res = solve_stage_milp(inst, time_limit=20, refine=False, threads=threads, heuristics=(), oa_rounds=0)
        statuses.append([r.status for r in res.runs])
    assert all(s == ["optimal"] * 2 for s in statuses), statuses
