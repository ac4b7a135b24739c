"""verification.bench_streamer: the wall time of a run over its attempts."""

from verification.bench_streamer import series_wall


def test_series_wall_sums_the_attempts_of_a_resumed_run(tmp_path):
    # attempt 1 reached 3 s at its last kept row; the resumed attempt restarts its clock
    (tmp_path / "series.csv").write_text("t,wall_s\n0,1.0\n1,2.0\n2,3.0\n3,0.5\n4,1.5\n")
    assert series_wall(tmp_path / "series.csv") == 1.0 + 1.0 + 1.0 + 0.5 + 1.0
    assert series_wall(tmp_path / "missing.csv") is None


def test_a_set_makes_another_case_with_the_setting_in_both_runs():
    from verification.bench_streamer import bench_case

    base = bench_case("quick")
    ga = bench_case("quick", ('numerics.time.scheme="generalized-alpha"',))
    assert ga.key != base.key  # its own cache folder: the preset's case is not overwritten
    scenes = ga.scenes()
    assert {n: s.numerics.time_scheme for n, s in scenes.items()} == {
        "fsi": "generalized-alpha", "replay": "generalized-alpha"}
    assert base.scenes()["fsi"].numerics.time_scheme == "bdf2"


def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys):
    import pytest

    from verification.bench_streamer import main

    for argv in (["--set", "numerics.time.rho_inf=2"], ["--tag", "a/b"]):
        with pytest.raises(SystemExit) as exc:
            main(["--preset", "quick", "--out", str(tmp_path / "o"), *argv])
        assert exc.value.code == 2
        assert ("rho_inf" in capsys.readouterr().err) == (argv[0] == "--set")
    assert not (tmp_path / "o").exists()
