"""Task keys are stable: they depend on what is measured, not on labels or order."""

from __future__ import annotations

from benchmarks.config import config_from_dict
from benchmarks.tasks import expand, task_key

import pytest

from seamless.errors import InputError


def _cfg(methods, instances=None):
    return config_from_dict({
        "name": "t", "time_limit": 10,
        "instances": instances or [{"family": "g", "generator": "generate", "K": [3, 4], "M": [1], "seeds": [0, 1]}],
        "methods": methods,
    })


def test_key_is_a_fixed_function_of_the_task():
    # computed once and written down: a change of the hashing would orphan every stored row
    recipe = {"generator": "generate", "K": 3, "M": 1, "seed": 0, "params": {}}
    assert task_key(recipe, "pmtp", {}, 10.0, 0) == task_key(dict(reversed(recipe.items())), "pmtp", {}, 10, 0)
    assert task_key(recipe, "pmtp", {}, 10.0, 0) == "3a11bbb838c048ff"


def test_labels_and_order_do_not_change_keys():
    a = {t.key for t in expand(_cfg([{"method": "pmtp"}, {"method": "ttp"}]))}
    b = {t.key for t in expand(_cfg([{"method": "ttp", "label": "x"}, {"method": "pmtp", "label": "y"}]))}
    assert a == b and len(a) == 8


def test_options_limits_and_repetitions_change_keys():
    base = {t.key for t in expand(_cfg([{"method": "stage-milp"}]))}
    other = {t.key for t in expand(_cfg([{"method": "stage-milp", "options": {"flow": "single"}}]))}
    longer = {t.key for t in expand(_cfg([{"method": "stage-milp", "time_limit": 20}]))}
    assert not base & other and not base & longer


def test_k_filters():
    tasks = expand(_cfg([{"method": "pmtp", "max_K": 3}, {"method": "ttp", "min_K": 4}]))
    assert {(t.method, t.recipe["K"]) for t in tasks} == {("pmtp", 3), ("ttp", 4)}


def test_duplicate_task_is_an_error():
    with pytest.raises(InputError) as err:
        expand(_cfg([{"method": "pmtp"}, {"method": "pmtp", "label": "again"}]))
    assert err.value.field == "methods[1]"
