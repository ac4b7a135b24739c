"""Stage 4a from the command line: Turek–Hron scenes, time series, checkpoints and --resume."""

import csv
import json

import numpy as np
import pytest

from streamer.cli import main

COARSE_TH = ["--set", "numerics.mesh.interface_size=0.02", "--set", "numerics.mesh.biofilm_size=0.02",
             "--set", "numerics.mesh.wake_size=0.04", "--set", "numerics.mesh.far_size=0.08"]


def _series(folder):
    with open(folder / "series.csv") as fh:
        return list(csv.DictReader(fh))


def test_run_csm1_steady(tmp_path):
    out = tmp_path / "csm1"
    assert main(["run", "turek-hron-csm1", "--out", str(out), "--quiet"] + COARSE_TH) == 0
    s = json.loads((out / "summary.json").read_text())
    r = s["results"]
    assert r["steady"] and s["components"] == ["mesh:channel:flag", "solid:svk:static"]
    # CSM1 reference: u_y(A) = -66.10 mm (within 5 % on this coarse mesh)
    assert r["tip_uy"] == pytest.approx(-66.10e-3, rel=0.05)
    assert "flow" not in s["unknowns"] and (out / "deformed_mesh.png").exists()


@pytest.mark.parametrize("scheme", ["bdf2", "generalized-alpha"])
def test_csm3_checkpoint_resume_equals_straight_run(tmp_path, scheme):
    """N steps, --resume, N more steps: the same series as 2N straight steps (generalized-α: the
    checkpoint carries ∂_t x, which its next step needs).

    A resumed run starts with a fresh factorisation where the straight run reuses an old one, so
    the two agree to the Newton tolerance (1e-10 here), not to the last bit."""
    common = ["--quiet", "--set", "numerics.time.dt=0.01", "--set", "numerics.fsi.newton_tol=1e-10",
              "--set", f'numerics.time.scheme="{scheme}"'] + COARSE_TH
    straight, part = tmp_path / "straight", tmp_path / "part"
    assert main(["run", "turek-hron-csm3", "--out", str(straight), "--set", "numerics.time.end=0.2"] + common) == 0
    assert main(["run", "turek-hron-csm3", "--out", str(part), "--set", "numerics.time.end=0.1"] + common) == 0
    assert (part / "checkpoint.npz").exists()
    assert main(["run", "turek-hron-csm3", "--resume", str(part), "--set", "numerics.time.end=0.2"] + common) == 0
    a, b = _series(straight), _series(part)
    assert len(a) == len(b) == 21
    for key in ("t", "tip_ux", "tip_uy"):
        x = np.array([float(r[key]) for r in a])
        y = np.array([float(r[key]) for r in b])
        assert np.abs(x - y).max() <= 1e-9 * max(np.abs(x).max(), 1e-30), key
    s = json.loads((part / "summary.json").read_text())
    assert s["results"]["t_final"] == pytest.approx(0.2)


def test_resume_from_another_scene_is_refused(tmp_path, capsys):
    part = tmp_path / "part"
    common = ["--quiet", "--set", "numerics.time.dt=0.01", "--set", "numerics.time.end=0.02"] + COARSE_TH
    assert main(["run", "turek-hron-csm3", "--out", str(part)] + common) == 0
    before = sorted(p.name for p in part.iterdir())
    code = main(["run", "turek-hron-csm3", "--resume", str(part), "--set", "numerics.time.end=0.04",
                 "--set", "materials.biofilm.youngs_modulus=2e6"] + common)
    assert code == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "another scene" in err and "Traceback" not in err
    assert sorted(p.name for p in part.iterdir()) == before


def test_resume_of_a_steady_scene_is_refused(tmp_path, capsys):
    assert main(["run", "static", "--resume", str(tmp_path), "--quiet"]) == 2
    assert "does not step in time" in capsys.readouterr().err


def test_sigterm_keeps_what_was_computed(tmp_path):
    """A run killed with SIGTERM (a batch system's stop) writes its summary, series and a last
    checkpoint, reports the interruption, and can be resumed."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "streamer.cli", "run", "turek-hron-csm3", "--quiet", "--out", str(out),
           "--set", "numerics.time.end=100", "--set", "numerics.time.dt=0.01"] + COARSE_TH
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        if (out / "series.csv").exists() and len((out / "series.csv").read_text().splitlines()) > 5:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "stopped at t =" in err and "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert "interrupted" in s["failures"] and 0 < s["results"]["t_final"] < 100
    from streamer.observers import load_checkpoint

    state, _, rows = load_checkpoint(out)
    assert state.t == pytest.approx(s["results"]["t_final"]) and len(rows) == state.step + 1


def test_kick_seeds_only_the_tail_velocity():
    """numerics.fsi.kick: a transverse velocity in the elastic tail and nowhere else (rigid body:
    a Gaussian in the near wake, zero on the body)."""
    from streamer.fsi_model import build_fsi_model
    from streamer.scene import load_scene

    coarse = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
              "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4"]
    m = build_fsi_model(load_scene("standard", coarse))
    pr = m.problem
    dx = m.kick_field(0.02)
    vy = pr.index(1, pr.solid_dofs)
    assert np.all(dx[vy] == 0.02) and np.count_nonzero(dx) == vy.size
    r = build_fsi_model(load_scene("rigid-unsteady", coarse))
    rp = r.problem
    seeded = rp.apply_dirichlet(r.kick_field(0.02), 0.0)  # as initial_state applies it
    vy_all = seeded[rp.index(1, np.arange(rp.N2))]
    g = r.scene.geometry
    behind = rp.nearest_dof((g.head_center[0] + g.head_diameter, g.head_center[1] + 0.6 * g.head_diameter))
    assert vy_all[behind] > 0.01  # the Gaussian's centre region, in the fluid
    import skfem

    on_body = skfem.Basis(rp.mesh, skfem.ElementTriP2()).get_dofs(rp.mesh.boundaries["head_surface"]).all()
    assert np.all(vy_all[on_body] == 0.0)  # no-slip kept
    assert load_scene("standard").numerics.kick == 0.02


def test_fingerprint_ignores_keys_that_do_not_define_the_state():
    """A resume may change the recording window, or (transport off) the transport's keys; it may
    not change what the state is made of."""
    from streamer.fsi_model import scene_fingerprint
    from streamer.scene import load_scene

    base = scene_fingerprint(load_scene("standard"))
    for same in (["numerics.replay.record_window=0.02"], ["numerics.transport_mesh.interface_size=1e-5"],
                 ["numerics.replay.cache=false"], ["numerics.time.end=2.0"]):
        assert scene_fingerprint(load_scene("standard", same)) == base, same
    for other in (["materials.biofilm.youngs_modulus=1000"], ["physics.transport=coupled"],
                  ["numerics.mesh.interface_size=3e-5"], ["boundaries.outlet=do-nothing"],
                  ['numerics.time.scheme="generalized-alpha"']):
        assert scene_fingerprint(load_scene("standard", other)) != base, other
    # ρ∞ defines a generalized-α run's state, and nothing of a BDF2 run's
    ga = ['numerics.time.scheme="generalized-alpha"']
    assert scene_fingerprint(load_scene("standard", ga + ["numerics.time.rho_inf=0.8"])) != \
        scene_fingerprint(load_scene("standard", ga))
    assert scene_fingerprint(load_scene("standard", ["numerics.time.rho_inf=0.8"])) == base


def test_a_key_added_later_leaves_older_fingerprints_alone_at_its_old_value():
    """``boundaries.outlet`` came after runs were recorded with the traction-free outlet: at that
    value the key does not enter the hash, so their checkpoints still resume (a scene echo
    without the key, as older summaries have it, gives the same fingerprint)."""
    from streamer.fsi_model import scene_fingerprint
    from streamer.scene import load_scene, scene_from_dict

    sc = load_scene("standard")
    assert sc.boundaries.outlet == "traction-free"
    older = sc.to_dict()
    del older["boundaries"]["outlet"]
    assert scene_fingerprint(scene_from_dict(older)) == scene_fingerprint(sc)
    assert "outlet" not in sc.identity_dict()["boundaries"]
    assert sc.identity_dict()["materials"] == sc.to_dict()["materials"]
    # a nested key (numerics.time.rho_inf) the same way
    del older["numerics"]["time"]["rho_inf"]
    assert scene_from_dict(older).identity_dict() == sc.identity_dict()
    assert "rho_inf" not in sc.identity_dict()["numerics"]["time"]
    assert "rho_inf" in load_scene("standard", ["numerics.time.rho_inf=0.8"]).identity_dict()["numerics"]["time"]


def test_generalized_alpha_is_for_the_fsi_steps_and_its_transport_steps_with_bdf2():
    from streamer.scene import SceneError, load_scene

    sc = load_scene("standard", ['numerics.time.scheme="generalized-alpha"'])
    assert sc.numerics.time_scheme == "generalized-alpha" and sc.numerics.transport_time_scheme == "bdf2"
    assert load_scene("standard").numerics.transport_time_scheme == "bdf2"
    with pytest.raises(SceneError, match="generalized-alpha.*not allowed"):
        load_scene("slab-transient", ['numerics.time.scheme="generalized-alpha"'])
    with pytest.raises(SceneError, match="generalized-alpha.*not allowed"):
        load_scene("static", ['numerics.time.scheme="generalized-alpha"'])
    for bad in ("-0.1", "1.5"):
        with pytest.raises(SceneError, match="rho_inf"):
            load_scene("standard", [f"numerics.time.rho_inf={bad}"])
