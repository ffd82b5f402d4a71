"""The validation workflow scored on logs of the independent generator (gen.py), by measured-data.md's "right".

Normal run: three representative cases (a clean flight, a one-effect flight, an out-of-library flight), each
judged right. VTVL_TEST_FULL=1: every case of cases.py, at least 95 % right (issue 16's acceptance).
"""
import os

import pytest

import cases as cs
import gen
import score

FULL = os.environ.get("VTVL_TEST_FULL") == "1"


@pytest.fixture(scope="module")
def log_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("independent_logs")


@pytest.mark.parametrize("name", cs.REPRESENTATIVE)
def test_representative_case_is_right(log_dir, name):
    gen.write_case(cs.BY_NAME[name], log_dir)
    frac, rows = score.score(log_dir, [name])
    assert rows[0]["right"], rows[0]


if FULL:  # defined only under VTVL_TEST_FULL=1 (make test-full), so the normal run neither runs nor skips it
    def test_full_set_at_least_95_percent_right(log_dir):
        frac, rows = score.score(log_dir, generate=True)
        assert frac >= 0.95, [r for r in rows if not r["right"]]
