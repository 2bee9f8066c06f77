"""The bounded per-process table of remembered values (fmu_common.remembered)."""
from fmu_common.remembered import remembered


def test_values_are_made_once_per_key_and_a_full_table_is_emptied():
    table, made = {}, []

    def make(k):
        made.append(k)
        return [k]

    assert remembered(table, "a", lambda: make("a"), 2) == ["a"]
    assert remembered(table, "a", lambda: make("a"), 2) is table["a"]   # not made again
    remembered(table, "b", lambda: make("b"), 2)
    assert made == ["a", "b"] and len(table) == 2
    remembered(table, "c", lambda: make("c"), 2)   # full: emptied, then "c"
    assert list(table) == ["c"] and made == ["a", "b", "c"]
