"""The BioTac filter (eq. 1, 2) and the reference that keeps a steady contact detected."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.base import BIOTAC_ELECTRODE_SLOTS, BIOTAC_FRAME_RATE_HZ, BIOTAC_PDC_SLOT, FINGERS, FingertipFrame
from drivers.fingertips.biotac_sp import BIOTAC_SP
from tests.tolerance import assert_close
from trees.numerics.detector import ContactDetector
from trees.numerics.filters import lowpass

CHANNELS = ["electrodes", "pdc", "pac", "tac", "tdc"]


@given(st.integers(1, 200), st.floats(0.0, 0.999), st.integers(0, 2**31 - 1))
def test_vectorised_lowpass_equals_the_recursion(m, p, seed) -> None:
    rng = np.random.default_rng(seed)
    raw = rng.uniform(0, 4095, (m, 5))
    a0 = rng.uniform(0, 4095, 5)
    a, expected = a0.copy(), []
    for r in raw:
        a = p * a + (1 - p) * r
        expected.append(a)
    np.testing.assert_allclose(lowpass(a0, raw, p), np.array(expected), rtol=1e-9, atol=1e-6)


def test_counted_sensors_are_electrodes_pressure_and_temperature() -> None:
    slots = BIOTAC_SP.slots(CHANNELS)
    assert len(slots) == 28 and len(set(slots.tolist())) == 28
    assert BIOTAC_PDC_SLOT in slots


def _detector(adapt: bool = True) -> ContactDetector:
    return ContactDetector("biotac_sp", zeta=0.3, psi=5, channels=CHANNELS, full_scale_counts=200,
                           filter_p=0.98, adapt_out_of_contact=adapt)


def _frame(finger: str, values: np.ndarray) -> FingertipFrame:
    return FingertipFrame(finger, "biotac_sp", values.astype(np.uint16), 0.0, 0.0)


def _hold(adapt: bool, seconds: float = 30.0) -> list[bool]:
    """The thumb presses 400 counts into 8 electrodes and holds for ``seconds``."""
    rng = np.random.default_rng(7)
    detector = _detector(adapt)
    rest = np.full(54, 2800.0)
    pressed = rest.copy()
    pressed[list(BIOTAC_ELECTRODE_SLOTS[:8])] -= 400
    seen = []
    for i in range(int(seconds * BIOTAC_FRAME_RATE_HZ)):
        thumb = (rest if i < 40 else pressed) + rng.normal(0, 3, 54)
        frames = {f: [_frame(f, thumb if f == "thumb" else rest + rng.normal(0, 3, 54))] for f in FINGERS}
        seen.append(bool(detector.update(frames)[0]))
    return seen


def test_steady_contact_stays_detected_through_a_30_s_hold() -> None:
    seen = _hold(adapt=True)
    assert not any(seen[:40])
    assert all(seen[40:])


def test_literal_filter_lets_a_steady_contact_fade() -> None:
    seen = _hold(adapt=False)
    assert seen[40] and not seen[-1]  # the pitfall the adaptive reference avoids


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3), st.integers(0, 3)), min_size=1, max_size=12),
       st.integers(0, 2**31 - 1))
def test_grouping_of_frames_does_not_change_the_literal_filter(groups, seed) -> None:
    """Frames fed one at a time or in per-tick batches give the same activations."""
    rng = np.random.default_rng(seed)
    one, batched = _detector(adapt=False), _detector(adapt=False)
    for counts in groups:
        frames = {f: [_frame(f, rng.uniform(1500, 3200, 54)) for _ in range(n)]
                  for f, n in zip(FINGERS, counts, strict=True)}
        batched.update(frames)
        for f in FINGERS:
            for frame in frames[f]:
                one.update({f: [frame]})
    np.testing.assert_allclose(one.reference, batched.reference, rtol=1e-9)
    for f in FINGERS:
        np.testing.assert_allclose(one.activation[f], batched.activation[f], rtol=1e-9, atol=1e-12)


def test_contact_released_is_no_longer_detected() -> None:
    detector = _detector()
    rest = np.full(54, 2800.0)
    pressed = rest.copy()
    pressed[list(BIOTAC_ELECTRODE_SLOTS[:8])] = 2300
    detector.update({f: [_frame(f, rest)] for f in FINGERS})
    assert detector.update({"thumb": [_frame("thumb", pressed)]}).tolist() == [True, False, False]
    assert detector.update({"thumb": [_frame("thumb", rest)]}).tolist() == [False, False, False]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5), st.integers(0, 5)), min_size=1, max_size=12),
       st.integers(0, 2**31 - 1))
def test_wts_detector_takes_the_newest_frame_however_frames_are_grouped(groups, seed) -> None:
    """WTS-FT: per finger, the newest frame decides (no filter state), whether each finger is
    fed alone or all three together with several frames each."""
    from drivers.base import FingertipFrame
    from trees.numerics.detector import ContactDetector

    def wts() -> ContactDetector:
        return ContactDetector("wts_ft", zeta=0.3, psi=3, channels=["cells"], full_scale_counts=4095)

    rng = np.random.default_rng(seed)
    together, alone = wts(), wts()
    for counts in groups:
        frames = {f: [FingertipFrame(f, "wts_ft", rng.integers(0, 4096, 32).astype(np.uint16), 0.0, 0.0)
                      for _ in range(n)] for f, n in zip(FINGERS, counts, strict=True)}
        got = together.update(frames)
        for f in FINGERS:
            alone.update({f: frames[f]})
        np.testing.assert_array_equal(got, alone.contact)
        for f in FINGERS:
            assert_close(together.activation[f], alone.activation[f])
