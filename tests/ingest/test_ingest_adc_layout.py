"""Sample layouts of raw ADC words: hand-derived word orders, encode -> decode identity for
every layout option (hypothesis), and bad options named in one line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ingest.adclayout import (
    COMPLEX_MODES,
    SCHEMES,
    Layout,
    decode_chirps,
    encode_chirps,
    merge_layout_options,
)
from radarlab.errors import InputError


def _words(values):
    return np.asarray(values, np.int16).reshape(1, -1)


def test_two_lane_groups_two_samples_as_i0_i1_q0_q1():
    # one chirp, 1 RX, 4 samples: words I0 I1 Q0 Q1 I2 I3 Q2 Q3
    lay = Layout.from_options({"scheme": "two_lane", "rx_mask": [0]})
    out = decode_chirps(_words([1, 2, 10, 20, 3, 4, 30, 40]), lay, 4)
    assert out.tolist() == [[[1 + 10j, 2 + 20j, 3 + 30j, 4 + 40j]]]


def test_two_lane_sample_swap_puts_q_first():
    lay = Layout.from_options({"scheme": "two_lane", "rx_mask": [0], "iq_order": "QI"})
    out = decode_chirps(_words([10, 20, 1, 2]), lay, 2)
    assert out.tolist() == [[[1 + 10j, 2 + 20j]]]


def test_two_lane_is_rx_major():
    # 2 RX, 2 samples: all of RX0 (I0 I1 Q0 Q1) then RX1
    lay = Layout.from_options({"scheme": "two_lane", "rx_mask": [0, 1]})
    out = decode_chirps(_words([1, 2, 3, 4, 5, 6, 7, 8]), lay, 2)
    assert out[0, 0].tolist() == [1 + 3j, 2 + 4j]
    assert out[0, 1].tolist() == [5 + 7j, 6 + 8j]


def test_four_lane_is_per_sample_i_of_all_rx_then_q():
    # TI readDCA1000 (xWR14xx): per sample I(RX0..RX3) then Q(RX0..RX3)
    lay = Layout.from_options({"scheme": "four_lane"})
    words = [1, 2, 3, 4, 11, 12, 13, 14, 5, 6, 7, 8, 15, 16, 17, 18]
    out = decode_chirps(_words(words), lay, 2)
    assert out[0, :, 0].tolist() == [1 + 11j, 2 + 12j, 3 + 13j, 4 + 14j]
    assert out[0, :, 1].tolist() == [5 + 15j, 6 + 16j, 7 + 17j, 8 + 18j]


def test_iq_pairs_is_per_sample_rx_interleaved():
    lay = Layout.from_options({"scheme": "iq_pairs", "rx_mask": [0, 1]})
    out = decode_chirps(_words([1, 2, 3, 4, 5, 6, 7, 8]), lay, 2)
    assert out[0, 0].tolist() == [1 + 2j, 5 + 6j]
    assert out[0, 1].tolist() == [3 + 4j, 7 + 8j]


def test_offset_binary_and_real():
    lay = Layout.from_options({"scheme": "two_lane", "rx_mask": [0], "complex": False, "offset_binary": True})
    # offset binary: 0x8000 is zero, 0x0000 is -32768, 0xFFFF is 32767
    words = np.array([0x8000, 0x0000, 0xFFFF, 0x8001], np.uint16).view(np.int16).reshape(1, -1)
    assert decode_chirps(words, lay, 4).tolist() == [[[0, -32768, 32767, 1]]]


def test_disabled_rx_slots_are_skipped():
    # 4 slots stored, RX 1 and 3 enabled; slots 0 and 2 hold a constant fill word
    lay = Layout.from_options({"scheme": "iq_pairs", "rx_mask": [1, 3], "rx_slots": 4})
    words = [7, 7, 1, 2, 7, 7, 3, 4]
    out = decode_chirps(_words(words), lay, 1)
    assert out[0, :, 0].tolist() == [1 + 2j, 3 + 4j]


@st.composite
def _case(draw):
    scheme = draw(st.sampled_from(SCHEMES))
    mode = draw(st.sampled_from(COMPLEX_MODES))
    slots = draw(st.integers(1, 4))
    rx = draw(st.lists(st.integers(0, slots - 1), min_size=1, max_size=slots, unique=True))
    opts = {
        "scheme": scheme,
        "complex_mode": mode,
        "offset_binary": draw(st.booleans()),
        "rx_mask": rx,
        "rx_slots": slots,
        "fill_word": draw(st.integers(-100, 100)),
    }
    if mode != "real":
        opts["iq_order"] = draw(st.sampled_from(["IQ", "QI"]))
    n_samples = 2 * draw(st.integers(1, 6))
    n_chirps = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**31))
    return opts, n_samples, n_chirps, seed


@settings(max_examples=150, deadline=None)
@given(_case())
def test_encode_then_decode_is_identity_for_every_layout(case):
    opts, n_samples, n_chirps, seed = case
    lay = Layout.from_options(opts)
    rng = np.random.default_rng(seed)
    shape = (n_chirps, lay.n_rx, n_samples)
    cube = rng.integers(-32768, 32768, shape).astype(np.float64)
    if lay.is_complex:
        cube = cube + 1j * rng.integers(-32768, 32768, shape)
    words = encode_chirps(cube, lay)
    assert words.shape == (n_chirps, lay.words_per_chirp(n_samples)) and words.dtype == np.int16
    back = decode_chirps(words, lay, n_samples)
    assert back.dtype == np.complex64
    assert np.array_equal(back, cube.astype(np.complex64))


@pytest.mark.parametrize(
    "opts, words",
    [
        ({"scheme": "three_lane"}, "scheme"),
        ({"iq_order": "IQQ"}, "iq_order"),
        ({"complex": True, "complex_mode": "real"}, "complex_mode"),
        ({"complex": False, "iq_order": "QI"}, "iq_order"),
        ({"rx_mask": [0, 0]}, "rx_mask"),
        ({"rx_mask": [0, 1, 2], "rx_slots": 2}, "rx_slots"),
        ({"lanes": 2}, "lanes"),
    ],
)
def test_bad_layout_names_the_option(opts, words):
    with pytest.raises(InputError, match=words) as err:
        Layout.from_options(opts, path="x.bin")
    assert "\n" not in str(err.value)


def test_contradiction_between_config_and_options_names_the_option():
    with pytest.raises(InputError, match="iq_order"):
        merge_layout_options({"iq_order": "QI"}, {"iq_order": "IQ"}, source="profile.cfg")
    assert merge_layout_options(
        {"iq_order": "QI"}, {"iq_order": "qi", "scheme": "two_lane"}, source="p.cfg"
    ) == {"iq_order": "qi", "scheme": "two_lane"}


def test_two_lane_needs_an_even_sample_count():
    with pytest.raises(InputError, match="odd n_samples"):
        Layout().check(255, "x.bin")
