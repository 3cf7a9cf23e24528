"""Our scenes' AO, pinned by reference images (references/). `pytest` compares them; after a
change you meant, `pytest --ssao-regenerate` (or the command a failure prints) accepts the new
images. A failure's images are side by side in ssao-report/index.html."""
import pytest

SIZE = "160x120"
CAMERA = dict(eye=(2.5, 2.5, 1.5), target=(0.0, 0.6, -3.2))  # as --eye=2.5,2.5,1.5 --target=0,0.6,-3.2


def test_crate_against_the_wall(ssao_image):
    # ssao's defaults, from our camera
    ssao_image.check("crate", "scenes/crate.obj", size=SIZE, **CAMERA)


@pytest.mark.parametrize("technique", ["hbao", "gtao", "bitmask"])
def test_room_with_each_technique(ssao_image, technique):
    # a bundled scene, the camera moved as `ssao render --orbit=20,5` would
    ssao_image.check(f"room-{technique}", "room", size=SIZE, technique=technique, orbit=(20, 5))


def test_crate_composite_at_half_res(ssao_image):
    # the colour x AO composite instead of the AO buffer
    ssao_image.check("crate-composite-half", "scenes/crate.obj", output="color", size=SIZE, half_res=True,
                     **CAMERA)


def test_the_ao_darkens_the_crates_foot(ssao_image):
    # a property beside the pinned image: where the crate meets the floor and the wall is
    # darker than the open floor in front
    ao = ssao_image.render("scenes/crate.obj", size=SIZE, **CAMERA)[:, :, 0]
    assert ao[-10:, :].mean() > 0.97 and ao.min() < 0.7
