"""Every registered controller's closed loop gives the numbers it gave before the fast path.

The reference (tests/loop_reference.py) was recorded at commit f016657, before the loop was
compiled; a change of the loop's arithmetic that moves any logged column beyond rounding fails
here, on either path, naming the run and the column. "Rounding" is 1e-9 of the column's scale,
or ten times what moving the start by one unit in the last place changes in that run (its
rounding spread, recorded with it: 1e-15 for most runs, far more for a saturated switching one).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests import loop_reference as ref

REFERENCE = np.load(ref.PATH)
RECORDED_ON = str(REFERENCE["_platform"])
same_platform = pytest.mark.skipif(
    ref.platform() != RECORDED_ON,
    reason=f"the reference was recorded on {RECORDED_ON}, this is {ref.platform()}",
)
# rounding: the compiled loop sums in another order than numpy / BLAS, and a closed loop
# carries a 1e-16 difference forward; 1e-9 of a column's scale is far below any effect
RTOL = 1e-9
SPREADS = 10.0  # a difference up to ten rounding spreads is rounding


def _compare(case, result) -> None:
    cols = ref.columns(result)
    for column, arr in cols.items():
        name = ref.key(*case, column)
        assert name in REFERENCE, f"{name}: logged now but not in the reference"
        want = REFERENCE[name]
        got = np.asarray(arr)[:: ref.STRIDE]
        assert got.shape == want.shape, f"{name}: shape {got.shape}, reference {want.shape}"
        spread = float(REFERENCE["spread/" + name])
        if want.dtype == bool:  # the share of flags that differ, against the share rounding flips
            flipped = float(np.mean(got != want)) if want.size else 0.0
            assert flipped <= SPREADS * spread, f"{name}: {flipped:.1%} of the flags differ"
            continue
        if not want.size:
            continue
        scale = max(float(np.abs(want).max()), 1e-12)
        err = float(np.abs(got - want).max())
        tol = max(RTOL * scale, SPREADS * spread)
        assert err <= tol, f"{name}: differs by {err:.3g} (scale {scale:.3g}, allowed {tol:.3g})"
    missing = {k for k in REFERENCE.files if k.startswith(ref.key(*case, ""))} - {
        ref.key(*case, c) for c in cols
    }
    assert not missing, f"in the reference but no longer logged: {sorted(missing)}"


@same_platform
@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
@pytest.mark.parametrize("case", ref.cases(), ids=lambda c: "/".join(c))
def test_loop_matches_the_recorded_reference(case, compiled):
    _compare(case, ref.run_case(*case, compiled=compiled))


@same_platform
def test_a_changed_number_is_caught():
    """The comparison fails when one logged value moves by more than rounding."""
    case = ("panda", "sine", "uk-arc")
    result = ref.run_case(*case)
    result.tau_cmd[20, 3] *= 1.0 + 1e-6
    with pytest.raises(AssertionError, match="tau_cmd"):
        _compare(case, result)
