"""verification.bench_streamer: the wall time of a run over its attempts."""

from verification.bench_streamer import series_wall


def test_series_wall_sums_the_attempts_of_a_resumed_run(tmp_path):
    # attempt 1 reached 3 s at its last kept row; the resumed attempt restarts its clock
    (tmp_path / "series.csv").write_text("t,wall_s\n0,1.0\n1,2.0\n2,3.0\n3,0.5\n4,1.5\n")
    assert series_wall(tmp_path / "series.csv") == 1.0 + 1.0 + 1.0 + 0.5 + 1.0
    assert series_wall(tmp_path / "missing.csv") is None
