"""Scene validation: every mistake is one clear message naming the key, value and what is allowed."""

import pytest

from streamer.scene import SceneError, load_scene, scene_from_dict, shipped_scenes

BAD = [
    # (overrides or raw dict, words the message must contain)
    ({"nonsense": 1}, ["unknown key", "nonsense"]),
    ({"geometry": {"thicknes": 1e-4}}, ["geometry.thicknes", "did you mean 'thickness'"]),
    ({"geometry": {"kind": "sphere"}}, ["geometry.kind", "'sphere'", "'slab'"]),
    ({"geometry": {"thickness": 0.0}}, ["geometry.thickness", "0.0", "> 0"]),
    ({"geometry": {"thickness": "thick"}}, ["geometry.thickness", "'thick'", "a number"]),
    ({"materials": {"substrate": {"diffusivity": -2.5e-9}}}, ["materials.substrate.diffusivity", "-2.5e-09", "> 0"]),
    ({"materials": {"fluid": {"viscosity": -1e-3}}}, ["materials.fluid.viscosity", "> 0"]),
    ({"materials": {"biofilm": {"poisson_ratio": 0.5}}}, ["materials.biofilm.poisson_ratio", "< 0.5"]),
    ({"materials": {"substrate": {"uptake_rate": -0.03}}}, ["materials.substrate.uptake_rate", ">= 0"]),
    ({"materials": {"substrate": {"half_saturation": 0}}}, ["materials.substrate.half_saturation", "> 0"]),
    ({"physics": {"reaction": "second-order"}}, ["physics.reaction", "'monod'"]),
    ({"physics": {"flow": "steady"}}, ["physics.flow", "slab", "'none'"]),
    ({"physics": {"structure": "elastic"}}, ["physics.structure", "slab", "'rigid'"]),
    ({"numerics": {"element_order": 3}}, ["numerics.element_order", "3", "1, 2"]),
    ({"numerics": {"element_order": 1.5}}, ["numerics.element_order", "1.5"]),
    ({"numerics": {"mesh": {"size": 2e-4}}}, ["numerics.mesh.size", "smaller than geometry.thickness"]),
    ({"numerics": {"time": {"dt": -0.1}}}, ["numerics.time.dt", "> 0"]),
    ({"physics": {"transport": "transient"}, "numerics": {"time": {"end": 1.0, "dt": 2.0}}},
     ["numerics.time.dt", "must not exceed"]),
    ({"numerics": {"supg": "yes"}}, ["numerics.supg", "true or false"]),
    ({"geometry": {"kind": "disk", "diameter": 1e-4}, "numerics": {"mesh": {"size": 6e-5}}},
     ["numerics.mesh.size", "disk radius"]),
    ({"geometry": {"kind": "channel", "head": {"diameter": 3.5e-3}}, "physics": {"flow": "steady"}},
     ["geometry.head.center", "inside the channel"]),
    ({"geometry": {"kind": "channel", "tail": {"tip_radius": 2e-4}}, "physics": {"flow": "steady"}},
     ["geometry.tail.tip_radius", "head radius"]),
    ({"geometry": {"kind": "channel", "tail": {"length": 0.02}}, "physics": {"flow": "steady"}},
     ["geometry.tail.length", "leave the channel"]),
    ({"geometry": {"kind": "channel", "tail": {"attachment": "rear", "taper": "straight", "root_width": 0.0}},
      "physics": {"flow": "steady"}}, ["geometry.tail.root_width = 0.0", "needs a root width"]),
    ({"geometry": {"kind": "channel", "tail": {"attachment": "tangent", "taper": "straight", "root_width": 1e-4}},
      "physics": {"flow": "steady"}}, ["geometry.tail.root_width = 0.0001", "teardrop", "takes none"]),
    ({"geometry": {"kind": "channel", "tail": {"attachment": "tangent", "taper": "curved", "root_width": 1e-4}},
      "physics": {"flow": "steady"}}, ["geometry.tail.root_width", "tangentially"]),
    ({"geometry": {"kind": "channel", "tail": {"attachment": "rear", "taper": "straight", "root_width": 1e-5}},
      "physics": {"flow": "steady"}}, ["geometry.tail.root_width", "2 tip_radius"]),
    ({"geometry": {"kind": "channel", "tail": {"attachment": "glued"}}, "physics": {"flow": "steady"}},
     ["geometry.tail.attachment", "'glued'", "'rear'"]),
    ({"geometry": {"kind": "channel", "tail": {"taper": "wavy"}}, "physics": {"flow": "steady"}},
     ["geometry.tail.taper", "'curved'"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "steady"}, "numerics": {"mesh": {"interface_size": 2e-4}}},
     ["numerics.mesh.interface_size", "head radius"]),
    ({"geometry": {"kind": "channel", "head": {"center": [1.5e-3]}}, "physics": {"flow": "steady"}},
     ["geometry.head.center", "pair of numbers"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "none"}}, ["physics.flow", "'steady'"]),
    ({"materials": {"substrate": 3}}, ["materials.substrate", "must be a table"]),
    ({"physics": {"transport": "replay"}}, ["physics.transport", "replay", "'steady' or 'transient'"]),
    ({"numerics": {"mesh": {"max_elements": 0}}}, ["numerics.mesh.max_elements", "> 0"]),
    # stage 4a: the elastic tail and unsteady flow
    ({"materials": {"biofilm": {"youngs_modulus": 0.0}}}, ["materials.biofilm.youngs_modulus", "> 0"]),
    ({"materials": {"biofilm": {"youngs_modulus": -4000.0}}}, ["materials.biofilm.youngs_modulus", "> 0"]),
    ({"materials": {"biofilm": {"poisson_ratio": -1.0}}}, ["materials.biofilm.poisson_ratio", "> -1"]),
    ({"materials": {"biofilm": {"density": 0.0}}}, ["materials.biofilm.density", "> 0"]),
    ({"materials": {"biofilm": {"law": "mooney"}}}, ["materials.biofilm.law", "'neo-hookean'"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "unsteady", "transport": "off"},
      "numerics": {"time": {"end": 0.1, "dt": 0.1}}}, ["numerics.time.dt", "smaller than", "end"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "unsteady", "transport": "off"},
      "numerics": {"time": {"dt": 0.0}}}, ["numerics.time.dt", "> 0"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "unsteady", "transport": "off"},
      "numerics": {"time": {"end": 0.1, "dt": 1e-3, "checkpoint_interval": 1e-4}}},
     ["numerics.time.checkpoint_interval", "at least numerics.time.dt"]),
    ({"geometry": {"kind": "channel", "tail": {"shape": "none"}},
      "physics": {"flow": "unsteady", "structure": "elastic", "transport": "off"},
      "numerics": {"time": {"end": 0.1, "dt": 1e-3}}}, ["physics.structure", "tail"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "unsteady", "transport": "steady"},
      "numerics": {"time": {"end": 0.1, "dt": 1e-3}}}, ["physics.transport", "'off'", "'coupled'"]),
    ({"geometry": {"kind": "channel"}, "physics": {"flow": "unsteady", "transport": "off"},
      "numerics": {"fsi": {"start": "moving"}}}, ["numerics.fsi.start", "'rest'"]),
    ({"numerics": {"mesh": {"max_elements": 1.5e6 + 0.5}}}, ["numerics.mesh.max_elements", "an integer"]),
]


@pytest.mark.parametrize("data,words", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_scene_values(data, words):
    with pytest.raises(SceneError) as exc:
        scene_from_dict(data)
    msg = str(exc.value)
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"
    assert "Traceback" not in msg and "\n" not in msg


@pytest.mark.parametrize("override,words", [
    ("physics.reaction=", ["physics.reaction"]),
    ("numerics.mesh.sise=1e-6", ["unknown key numerics.mesh.sise", "did you mean 'size'"]),
    ("materials=3", ["materials is a section"]),
    ("nokey", ["expected section.key=value"]),
    ("materials.substrate.diffusivity=fast", ["materials.substrate.diffusivity", "'fast'"]),
])
def test_bad_overrides(override, words):
    with pytest.raises(SceneError) as exc:
        load_scene("slab", [override])
    for w in words:
        assert w in str(exc.value)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[geometry\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(bad)
    with pytest.raises(SceneError, match="shipped scenes"):
        load_scene("no-such-scene")


@pytest.mark.parametrize("text", ["", "\n  \n", "# only a comment\n"])
def test_empty_scene_file_is_an_error(tmp_path, text):
    empty = tmp_path / "empty.toml"
    empty.write_text(text)
    with pytest.raises(SceneError) as exc:
        load_scene(empty)
    msg = str(exc.value)
    assert "empty.toml" in msg and "is empty" in msg and "geometry.kind" in msg and "\n" not in msg


def test_unset_lengths_scale_with_the_characteristic_length():
    from streamer.scene import SCHEMA

    mesh, tail = SCHEMA["numerics"]["mesh"], SCHEMA["geometry"]["tail"]
    # the paper's geometry keeps the defaults exactly
    static = load_scene("static").to_dict()
    assert static["numerics"]["mesh"]["wake_length"] == mesh["wake_length"].default
    assert static["geometry"]["tail"]["tip_radius"] == 2.0e-5
    # a head 10x the paper's: unset lengths 10x, given ones untouched
    d = 10 * SCHEMA["geometry"]["head"]["diameter"].default
    sc = scene_from_dict({"geometry": {"kind": "channel", "head": {"diameter": d, "center": [0.02, 0.015]},
                                       "channel": {"length": 0.12, "height": 0.03}},
                          "physics": {"flow": "steady"},
                          # Re 133 as the paper's (at its 0.4 m/s: 1332, refused as not laminar 2D)
                          "boundaries": {"inlet": {"velocity": 0.04}},
                          "numerics": {"mesh": {"interface_size": 1e-5}}})
    n, g = sc.numerics, sc.geometry
    assert n.interface_size == 1e-5
    for key, value in (("biofilm_size", n.biofilm_size), ("wake_size", n.wake_size),
                       ("wake_length", n.wake_length), ("far_size", n.far_size)):
        assert value == pytest.approx(10 * mesh[key].default, rel=1e-12), key
    assert g.tail_length == pytest.approx(4.5 * d, rel=1e-12)
    assert g.tip_radius == pytest.approx(10 * tail["tip_radius"].default, rel=1e-12)
    # a slab 10x thicker: its element size 10x
    slab = scene_from_dict({"geometry": {"thickness": 1e-3}})
    assert slab.numerics.mesh_size == pytest.approx(10 * mesh["size"].default, rel=1e-12)


def test_shipped_scenes_are_valid():
    names = shipped_scenes()
    assert {"slab", "disk", "slab-transient"} <= set(names)
    for n in names:
        sc = load_scene(n)
        assert sc.name == n


def test_defaults_are_table1_and_overrides_parse_toml():
    sc = load_scene("slab", ["materials.substrate.uptake_rate=0.06", "physics.reaction=first-order"])
    assert sc.materials.uptake_rate == 0.06
    assert sc.physics.reaction == "first-order"
    assert sc.materials.diffusivity == 2.5e-9 and sc.materials.half_saturation == 0.003
    assert sc.to_dict()["materials"]["substrate"]["uptake_rate"] == 0.06


def test_groups_follow_the_physics():
    g = load_scene("disk").groups()
    # head of Table 1: Φ² = k d²/(D c0) = 0.03 (3.33e-4)² / (2.5e-9 · 0.025) ≈ 53.2, M = 0.12
    assert g["Thiele2"] == pytest.approx(0.03 * 3.33e-4**2 / (2.5e-9 * 0.025))
    assert g["Monod"] == pytest.approx(0.12)
    assert "Re" not in g and "Pe" not in g  # no flow: no flow groups


def test_thiele_uses_the_biofilm_diffusivity():
    base = load_scene("disk").groups()["Thiele2"]
    half = load_scene("disk", ["materials.biofilm.diffusivity=1.25e-9"]).groups()["Thiele2"]
    assert half == pytest.approx(2 * base)


def test_tail_construction_keys_reach_the_geometry():
    """geometry.tail.{attachment,root_width,taper} build the StreamerGeometry the mesh is made of."""
    from streamer.channel import geometry_of

    sc = load_scene("static", ["geometry.tail.attachment=rear", "geometry.tail.root_width=2.5e-4",
                               "geometry.tail.taper=curved", "geometry.tail.tip_radius=1.5e-5"])
    g = geometry_of(sc)
    assert (g.tail_attachment, g.root_width, g.tail_taper, g.tip_radius) == ("rear", 2.5e-4, "curved", 1.5e-5)
    assert g.tail_outline().root_width == 2.5e-4
    td = geometry_of(load_scene("static", ["geometry.tail.attachment=tangent", "geometry.tail.taper=straight",
                                           "geometry.tail.root_width=0"]))
    assert td.is_teardrop and td.root_width is None
