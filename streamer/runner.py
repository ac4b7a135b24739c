"""Run one scene into a folder, resuming from its checkpoint: what ``streamer run`` does, as a library.

The command line (:mod:`streamer.cli`) and the sweeps (:mod:`streamer.sweep`) both call
:func:`run_in_folder`; a refusal (a checkpoint of another scene, one already past the end) is a
:class:`~streamer.scene.SceneError` raised before anything is written.
"""

from __future__ import annotations

from pathlib import Path

from .scene import Scene, SceneError, with_later_keys

__all__ = ["resume_point", "run_in_folder", "finished_run"]


def resume_point(scene: Scene, folder) -> tuple:
    """(state, series rows) of the checkpoint in ``folder`` for ``scene``; :class:`SceneError` if
    the scene does not step in time, the folder has no checkpoint, the checkpoint is another
    scene's, or it is not before the scene's end."""
    from .fsi_model import is_fsi_scene, scene_fingerprint
    from .observers import load_checkpoint

    if not is_fsi_scene(scene):
        raise SceneError(f"--resume {str(folder)!r} is not allowed: scene {scene.name!r} does not "
                         "step in time (only unsteady or elastic channel scenes checkpoint)")
    if not (Path(folder) / "checkpoint.npz").exists():
        raise SceneError(f"--resume {str(folder)!r} is not allowed: it holds no checkpoint.npz")
    state, fp, rows = load_checkpoint(folder)
    if fp != scene_fingerprint(scene):
        raise SceneError(f"--resume {str(folder)!r} is not allowed: its checkpoint was written "
                         f"by another scene (or other mesh/physics/materials) than {scene.name!r}; "
                         "expected a folder written by this scene")
    if state.t >= scene.numerics.t_end:
        raise SceneError(f"--resume {str(folder)!r}: the checkpoint is at t = {state.t:g} s, "
                         f"not before numerics.time.end = {scene.numerics.t_end:g} s; expected "
                         "a later end (--set numerics.time.end=...)")
    return state, rows


def finished_run(scene: Scene, folder) -> dict | None:
    """The summary of a run of ``scene`` in ``folder`` that reached the scene's end without a
    failure, or None (no summary, another scene, stopped early, or failed)."""
    import json

    from .fsi_model import is_fsi_scene

    path = Path(folder) / "summary.json"
    if not path.exists():
        return None
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if summary.get("failures") or with_later_keys(summary.get("scene") or {}) != scene.to_dict():
        return None
    if is_fsi_scene(scene):
        t_final = summary.get("results", {}).get("t_final")
        if t_final is None or t_final < scene.numerics.t_end - 1e-9 * scene.numerics.t_end:
            return None
    return summary


def run_in_folder(scene: Scene, out, quiet: bool = True, resume: str | Path | None = None,
                  command: str | None = None):
    """Run ``scene`` and write its files into ``out`` (summary.json, series, fields, figures;
    time-stepping scenes also checkpoints, cycle and surface files as they go).

    ``resume``: a folder whose checkpoint the run continues from (:func:`resume_point`);
    ``command``: recorded in the summary. Returns the :class:`~streamer.results.RunResult`
    (its ``failures`` say what did not work; the files hold everything computed).
    """
    from .fsi_model import is_fsi_scene
    from .io import fsi_observers, write_run
    from .model import run_scene

    out = Path(out)
    kwargs = {}
    if resume is not None:
        state, rows = resume_point(scene, resume)
        kwargs.update(resume=state, series_rows=rows)
    if is_fsi_scene(scene):
        kwargs["observers"] = fsi_observers(scene, out, quiet, kwargs.get("series_rows"))
    result = run_scene(scene, quiet=quiet, keep_going=True, **kwargs)
    if command:
        result.results["command"] = command
    write_run(result, out)
    return result
