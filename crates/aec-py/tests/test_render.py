"""BinocularEnv(render_mode="rgb_array").render(): left view, anaglyph, right view, windows."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aec
from aec.render import binocular_frame

YELLOW, CYAN = (255, 255, 0), (0, 255, 255)


def gray(view):
    return np.rint(np.clip(view, 0.0, 1.0) * 255).astype(np.uint8)


def border(x, y, side):
    """A mask of the one-pixel border of the square at (x, y) in a 160 x 160 view."""
    mask = np.zeros((160, 160), dtype=bool)
    mask[y : y + side, x : x + side] = True
    mask[y + 1 : y + side - 1, x + 1 : x + side - 1] = False
    return mask


@pytest.fixture(scope="module")
def rendered(tiny_config):
    env = aec.BinocularEnv(config=tiny_config, render_mode="rgb_array")
    obs, _ = env.reset(seed=1, options={"fixation_distance": 0.8, "stimulus_distance": 1.6})
    return env, obs, env.render()


def test_the_frame_is_the_left_view_the_anaglyph_and_the_right_view(rendered):
    env, obs, frame = rendered
    assert frame.shape == (160, 480, 3) and frame.dtype == np.uint8
    left, anaglyph, right = frame[:, :160], frame[:, 160:320], frame[:, 320:]
    assert np.array_equal(anaglyph[:, :, 0], gray(obs["left"]))
    assert np.array_equal(anaglyph[:, :, 1], gray(obs["right"]))
    assert np.array_equal(anaglyph[:, :, 2], gray(obs["right"]))
    marked = border(16, 16, 128) | border(48, 48, 64)
    for panel, view in ((left, obs["left"]), (right, obs["right"])):
        for channel in range(3):
            assert np.array_equal(panel[~marked, channel], gray(view)[~marked])
    # Verged 0.8 m off the stimulus: the eyes disagree, the anaglyph is not gray.
    assert np.abs(anaglyph[:, :, 0].astype(int) - anaglyph[:, :, 1]).mean() > 5


def test_the_windows_are_outlined_fine_in_yellow_and_coarse_in_cyan(rendered):
    env, _, frame = rendered
    assert env.windows == [("coarse", 16, 16, 128), ("fine", 48, 48, 64)]
    for panel in (frame[:, :160], frame[:, 320:]):
        assert (panel[border(48, 48, 64)] == YELLOW).all()
        assert (panel[border(16, 16, 128)] == CYAN).all()


def test_when_both_eyes_see_the_same_the_anaglyph_is_the_eye_view():
    view = np.random.default_rng(1).random((160, 160), dtype=np.float32)
    frame = binocular_frame(view, view)
    for panel in (frame[:, 160:320], frame[:, 320:]):
        assert np.array_equal(panel, frame[:, :160])
    assert np.array_equal(frame[:, :160, 0], gray(view))
    marked = binocular_frame(view, view, [("fine", 48, 48, 64)])
    assert np.array_equal(marked[:, 160:320], frame[:, :160]), "the anaglyph is not marked"


def test_the_smallest_of_several_windows_is_yellow_and_a_lone_window_cyan():
    """As aec replay marks them: by size, not by name (a lone scale is the coarse one of the
    paper's no-fine-scale ablation)."""
    views = np.zeros((20, 20)), np.zeros((20, 20))
    frame = binocular_frame(*views, [("wide", 0, 0, 20), ("narrow", 2, 3, 10)])
    assert tuple(frame[3, 2]) == YELLOW and tuple(frame[12, 11]) == YELLOW
    assert tuple(frame[0, 0]) == CYAN and tuple(frame[4, 3]) == (0, 0, 0)
    alone = binocular_frame(*views, [("fine", 2, 3, 10)])
    assert tuple(alone[3, 2]) == CYAN


@pytest.mark.parametrize("left, right, windows, message", [
    (np.zeros((8, 8)), np.zeros((8, 9)), (), "one shape"),
    (np.zeros(8), np.zeros(8), (), "2-D"),
    (np.zeros((8, 8)), np.zeros((8, 8)), [("fine", 4, 0, 6)], "not inside"),
])
def test_bad_views_or_windows_are_value_errors(left, right, windows, message):
    with pytest.raises(ValueError, match=message):
        binocular_frame(left, right, windows)


def test_the_rendering_environment_passes_gymnasiums_checker(tiny_config):
    check_env(aec.BinocularEnv(config=tiny_config, render_mode="rgb_array"))
