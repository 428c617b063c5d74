"""benchmarks/lp_bound.py: its JSON on a small day, and one line with exit 2 on bad arguments."""
import json

import pytest

from tests._benchmarks import load_benchmark

lp_bench = load_benchmark("lp_bound")


def test_it_reports_the_lp_bound_proving_the_search_optimal(capsys):
    assert lp_bench.main(["--day", "small-10h", "--seconds", "60"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["trips"], out["lower_bound_chain"], out["lns_fleet"]) == (80, 13, 14)
    assert out["lp"]["bound"] == 14 and out["lp"]["farley_lower"] > 13
    assert out["best_bound"] == 14 and out["lns_proven_optimal"] is True


@pytest.mark.parametrize("argv", [["--seconds", "0"], ["--band-s", "-1"], ["--by-line"]])
def test_bad_arguments_print_one_line_and_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        lp_bench.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lp_bound:")
