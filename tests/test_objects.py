"""The object catalogue: shipped objects load, bad files name the file, the entry and the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim_world.objects import ObjectFileError, load_catalogue, read_object_file

HOUSEHOLD = ("pringles", "glue_bottle", "tabasco", "mallow_pop", "cheez_it", "shampoo",
             "lipstick")


def test_shipped_catalogue_has_training_and_household_objects() -> None:
    catalogue = load_catalogue()
    assert {"cylinder", "cuboid", *HOUSEHOLD} <= set(catalogue)
    cheez_it = catalogue["cheez_it"]
    assert cheez_it.mass == pytest.approx(0.411) and cheez_it.size[1] == pytest.approx(0.06)


def test_signed_distance_of_box_and_cylinder() -> None:
    catalogue = load_catalogue()
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.035, 0.0], [0.0, 0.0, 0.08]])
    np.testing.assert_allclose(catalogue["cylinder"].signed_distance(points),
                               [-0.03, 0.005, 0.005], atol=1e-9)
    np.testing.assert_allclose(catalogue["cuboid"].signed_distance(points),
                               [-0.025, 0.01, 0.005], atol=1e-9)


@pytest.mark.parametrize("body,expected", [
    ('shape = "cone"\nradius = 0.03\nheight = 0.1\nmass = 0.1\nfriction = 1.0',
     "field 'shape': 'cone' is not one of"),
    ('shape = "box"\nsize = [0.05, 0.05]\nmass = 0.1\nfriction = 1.0',
     "field 'size': expected 3 finite numbers"),
    ('shape = "box"\nsize = [0.05, 0.05, 0.1]\nmass = -1\nfriction = 1.0',
     "field 'mass': expected a positive"),
    ('shape = "box"\nsize = [0.05, 0.12, 0.1]\nmass = 0.1\nfriction = 1.0',
     "field 'size': grasp width 120 mm exceeds"),
    ('shape = "box"\nsize = [0.05, 0.05, 0.1]\nmas = 0.1\nfriction = 1.0',
     "field 'mas': unknown field (did you mean 'mass'?)"),
    ('shape = "cylinder"\nradius = 0.03\nheight = 0.1\nmass = 0.1\nfriction = 1.0\n'
     'com_offset = [0, 0, 0.2]', "field 'com_offset'"),
])
def test_invalid_object_file_names_file_entry_and_field(tmp_path: Path, body: str,
                                                        expected: str) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(f'[[object]]\nname = "thing"\n{body}\n')
    with pytest.raises(ObjectFileError) as error:
        read_object_file(path)
    message = str(error.value)
    assert str(path) in message and "object #1 'thing'" in message and expected in message


def test_user_file_extends_the_catalogue(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('[[object]]\nname = "mug"\nshape = "cylinder"\nradius = 0.04\n'
                    'height = 0.1\nmass = 0.3\nfriction = 0.8\n')
    catalogue = load_catalogue([path])
    assert "mug" in catalogue and "cylinder" in catalogue
