"""tests/mutants.py stays usable as the code moves: every deliberate bug's original text is found
exactly once in the file it names (a mutant whose text went elsewhere would silently test
nothing under ``make mutants``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import mutants  # noqa: E402


def test_every_mutant_applies_to_exactly_one_place():
    bad = {name: why for name, why in mutants.check_texts(mutants.MUTANTS).items() if why}
    assert not bad, bad


def test_every_mutant_names_a_test_file_that_exists():
    missing = {m.name: m.test for m in mutants.MUTANTS if not (mutants.ROOT / m.test).is_file()}
    assert not missing, missing
