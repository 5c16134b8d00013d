import numpy as np
import pytest
import yaml
from PIL import Image

from explorl.core.errors import MapFormatError
from explorl.core.types import Pose2
from explorl.world.gridmap import GridMap
from explorl.world.map_io import as_ground_truth, image_to_grid, load_map, parse_map_yaml, save_map
from explorl.world.world import world_from_map_file


def _write(tmp_path, pixels, **fields):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / "map.png")
    doc = {
        "image": "map.png",
        "resolution": 0.05,
        "origin": [-1.0, -2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    doc.update(fields)
    (tmp_path / "map.yaml").write_text(yaml.safe_dump(doc))
    return tmp_path / "map.yaml"


def test_trinary_thresholds_like_map_server(tmp_path):
    # grey 254 free, 0 occupied, 205 unknown; 100 -> occ 0.61 unknown, 60 -> 0.76 occupied, 220 -> 0.137 free
    path = _write(tmp_path, [[254, 0, 205], [100, 60, 220]])
    grid, meta = load_map(path)
    assert meta.mode == "trinary"
    # image row 0 is the top: it becomes the last grid row
    np.testing.assert_array_equal(grid.data, [[-1, 100, 0], [0, 100, -1]])
    assert grid.origin == (-1.0, -2.0, 0.0)


def test_negate_and_scale_mode(tmp_path):
    path = _write(tmp_path, [[0, 255, 150]], negate=1, mode="scale")
    grid, _ = load_map(path)
    # negate: 0 reads as 255 (free), 255 as 0 (occupied); 150 -> 105 -> occ 0.588 -> 1 + 98 * ratio
    occ = (255 - (255 - 150)) / 255.0
    expected = int(1 + 98 * (occ - 0.196) / (0.65 - 0.196))
    np.testing.assert_array_equal(grid.data, [[0, 100, expected]])


def test_rgb_and_alpha(tmp_path):
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (254, 254, 254, 255)
    rgba[0, 1] = (0, 0, 0, 255)
    rgba[0, 2] = (205, 205, 205, 255)
    meta = parse_map_yaml(_write(tmp_path, [[0]]))
    np.testing.assert_array_equal(image_to_grid(rgba, meta), [[0, 100, -1]])


@pytest.mark.parametrize("fmt", ["pgm", "png"])
def test_save_load_exact_trinary(tmp_path, fmt):
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(37, 53))
    g = GridMap(data, 0.05, (-3.2, 1.15, 0.0))
    path = save_map(g, tmp_path / "out" / "map.yaml", image_format=fmt)
    back, meta = load_map(path)
    np.testing.assert_array_equal(back.data, g.data)
    assert back.resolution == g.resolution and back.origin == g.origin and meta.mode == "trinary"
    raw = (tmp_path / "out" / f"map.{fmt}").read_bytes()
    if fmt == "pgm":
        assert raw.startswith(b"P5\n")


def test_save_load_exact_scale(tmp_path):
    # every value map_server's scale mode can produce with the default thresholds: 1 .. 98, and
    # unknown through a transparent pixel (the file becomes a grey + alpha PNG)
    values = np.array([[-1, 0, 100, *range(1, 99)]], dtype=np.int8)
    g = GridMap(values, 0.1)
    back, meta = load_map(save_map(g, tmp_path / "m.yaml"))
    assert meta.mode == "scale" and meta.image == "m.png"
    np.testing.assert_array_equal(back.data, values)
    with pytest.raises(MapFormatError, match="99"):
        save_map(GridMap(np.array([[99]], dtype=np.int8), 0.1), tmp_path / "n.yaml")


def test_ground_truth_unknown_is_solid():
    g = GridMap(np.array([[0, -1, 100, 40]], dtype=np.int8), 0.1)
    np.testing.assert_array_equal(as_ground_truth(g).data, [[0, 100, 100, 100]])


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        ({"resolution": 0}, "resolution"),
        ({"resolution": "fine"}, "resolution"),
        ({"origin": [1, 2]}, "origin"),
        ({"origin": "zero"}, "origin"),
        ({"image": "missing.png"}, "image"),
        ({"mode": "fancy"}, "mode"),
        ({"negate": 3}, "negate"),
        ({"free_thresh": 0.9}, "free_thresh"),
    ],
)
def test_bad_yaml_fields_named(tmp_path, edit, field):
    path = _write(tmp_path, [[254]], **edit)
    with pytest.raises(MapFormatError) as exc:
        load_map(path)
    assert exc.value.field == field
    assert str(path) in str(exc.value)


THRESHOLDS = "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def test_unreadable_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    with pytest.raises(MapFormatError, match="yaml"):
        load_map(bad)
    with pytest.raises(MapFormatError, match="not found"):
        load_map(tmp_path / "nope.yaml")
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(MapFormatError, match="nested too deeply"):
        load_map(deep)
    plain = "image: junk.png\nresolution: 0.05\norigin: [0, 0, 0]\n"
    junk = tmp_path / "junk.yaml"
    for key in ("negate", "occupied_thresh", "free_thresh"):
        kept = "".join(line + "\n" for line in THRESHOLDS.splitlines() if not line.startswith(key))
        junk.write_text(plain + kept)
        with pytest.raises(MapFormatError, match=f"{key}: missing"):
            load_map(junk)
    junk = tmp_path / "junk.yaml"
    junk.write_text(f"image: junk.png\nresolution: 0.05\norigin: [0, 0, 0]\n{THRESHOLDS}")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(MapFormatError, match="cannot read"):
        load_map(junk)


def test_world_needs_free_cell_and_free_start(tmp_path):
    path = _write(tmp_path, [[0, 0], [0, 0]])
    with pytest.raises(MapFormatError, match="no free cell"):
        world_from_map_file(path)
    path = _write(tmp_path, np.full((40, 40), 254), origin=[-1.0, -1.0, 0.0])
    world_from_map_file(path)  # (0, 0) lies inside
    path = _write(tmp_path, np.full((40, 40), 254), origin=[5.0, 5.0, 0.0])
    w = world_from_map_file(path)  # (0, 0) lies outside: the default start, with clearance
    assert w.start_source == "default" and w.clearance_at(w.spawn.x, w.spawn.y) >= 0.25
    with pytest.raises(MapFormatError) as exc:
        world_from_map_file(path, spawn=Pose2(5.02, 5.02, 0.0))  # inside, but 0.02 m from the edge
    assert exc.value.field == "start"
    corridor = np.full((40, 40), 0)
    corridor[18:21, :] = 254  # a 0.15 m wide corridor: no cell has the robot's clearance
    with pytest.raises(MapFormatError, match="clearance"):
        world_from_map_file(_write(tmp_path, corridor, origin=[0.0, 0.0, 0.0]))


@pytest.mark.shared
@pytest.mark.parametrize("name", ["aws_house", "aws_bookstore"])
def test_reference_maps_import_and_round_trip(reference_maps, tmp_path, name):
    grid, meta = load_map(reference_maps / name / "map.yaml")
    assert meta.resolution == 0.05
    free_m2 = grid.free_area_m2()
    assert 150 < free_m2 < 165
    back, _ = load_map(save_map(grid, tmp_path / "map.yaml"))
    np.testing.assert_array_equal(back.data, grid.data)
    world = world_from_map_file(reference_maps / name / "map.yaml")
    assert world.truth.value_at(0.0, 0.0) == 0
    assert len(world.landmarks) > 500


def test_empty_image_is_an_error(tmp_path):
    (tmp_path / "map.pgm").write_bytes(b"P5\n0 0\n255\n")
    (tmp_path / "map.yaml").write_text(f"image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n{THRESHOLDS}")
    with pytest.raises(MapFormatError) as exc:
        load_map(tmp_path / "map.yaml")
    assert exc.value.field == "image"


def test_the_default_start_is_the_whole_map_formulas_in_blocks() -> None:
    """The capped clearances and the block-by-block search give the start the whole-map computation
    gives: the least hypot(x, y) + 1e-9 x rank over the largest region with the robot's clearance when
    the origin lies in it with 0.5 m of clearance, else over its cells with 1 m (else 0.5 m)."""
    from scipy import ndimage

    from explorl.world.gridmap import GridMap
    from explorl.world.world import START_ROOM_M, default_start

    rng = np.random.default_rng(2)
    data = np.where(rng.random((120, 90)) < 0.04, 100, 0).astype(np.int8)
    data = np.where(ndimage.binary_dilation(data == 100, iterations=2), 100, 0).astype(np.int8)
    sparse = np.where(rng.random((160, 140)) < 0.002, 100, 0).astype(np.int8)
    cases = [(data, (-2.0, -3.0, 0.0)), (data, (1.0, 2.0, 0.0)), (sparse, (-1.0, -1.0, 0.0)),
             (sparse, (-3.5, -4.0, 0.0)), (sparse, (1.0, 2.0, 0.0))]  # fmt: skip
    rules = set()
    for values, origin in cases:
        truth = GridMap(values, 0.05, origin)
        r = 0.15 + 0.1
        clear = truth.clearance_m()
        labels, _ = ndimage.label(clear >= r)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        main = labels == int(np.argmax(sizes))
        cell = truth.cell_index(0.0, 0.0)
        mask, rule = main, "origin"
        if cell is None or not main[cell[1], cell[0]] or clear[cell[1], cell[0]] < START_ROOM_M[-1]:
            rule = "least"
            for room in START_ROOM_M:
                if (main & (clear >= room)).any():
                    mask, rule = main & (clear >= room), f"{room} m"
                    break
        rules.add(rule)
        iy, ix = np.nonzero(mask)
        x, y = truth.cell_to_world(ix, iy)
        k = int(np.argmin(np.hypot(x, y) + 1e-9 * np.arange(len(x))))
        for cells in (1 << 20, 700):  # one block, and blocks of 7 rows
            got = default_start(truth, cells=cells)
            assert (got.x, got.y) == (float(x[k]), float(y[k]))
    assert {"origin", "1.0 m"} <= rules  # both branches met (an origin 0.38 m from a speck moves)


def test_a_floor_plan_whose_origin_is_in_a_wall_starts_clear_of_the_walls(tmp_path):
    """Where the origin is no place to start, the default start keeps 1 m from every wall if the map has
    such a place (the nearest cell with only the robot's clearance lies against a wall), else 0.5 m."""
    room = np.full((100, 100), 0)
    room[10:90, 10:90] = 254  # a 4 m x 4 m room, 0.05 m cells; the origin at its lower-left corner
    w = world_from_map_file(_write(tmp_path, room, origin=[-0.55, -0.55, 0.0]))
    assert w.start_source == "default"
    assert w.clearance_at(0.0, 0.0) < 0.25  # the origin lies against the wall: no place to start
    assert 1.0 <= w.clearance_at(w.spawn.x, w.spawn.y) < 1.1
    near_wall = np.full((100, 100), 0)
    near_wall[10:90, 10:90] = 254  # the same room, the origin free but 0.3 m from its left wall
    w = world_from_map_file(_write(tmp_path, near_wall, origin=[-0.8, -2.5, 0.0]))
    assert 0.25 <= w.clearance_at(0.0, 0.0) < 0.5
    assert 1.0 <= w.clearance_at(w.spawn.x, w.spawn.y) < 1.1
    corridor = np.full((100, 100), 0)
    corridor[10:90, 38:62] = 254  # 1.2 m wide: no cell has 1 m of clearance, the middle has 0.5 m
    w = world_from_map_file(_write(tmp_path, corridor, origin=[-2.5, -0.55, 0.0]))
    assert 0.5 <= w.clearance_at(w.spawn.x, w.spawn.y) < 0.6
