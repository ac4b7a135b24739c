"""verification.bench_fsi: its refusals (the timings themselves are benchmarks, not tests)."""

import pytest

from verification.bench_fsi import main


def test_a_start_folder_without_checkpoint_is_refused_before_any_work(tmp_path):
    with pytest.raises(SystemExit, match="holds no checkpoint.npz"):
        main(["--case", "standard", "--from", str(tmp_path), "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_zero_steps_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main(["--steps", "0", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())
