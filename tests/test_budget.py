import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nbvplan.budget import MPH, Budget, parse_speed, segment_clearance
from nbvplan.errors import InputError
from nbvplan.policy import plan
from nbvplan.scoring import make_scorer


@pytest.mark.parametrize("text, mps", [("4mph", 1.78816), ("1.8m/s", 1.8), ("6.5km/h", 6.5 / 3.6), ("2", 2.0), (" 3 MPH ", 3 * MPH)])
def test_speed_strings(text, mps):
    assert parse_speed(text) == pytest.approx(mps, rel=1e-12)


@pytest.mark.parametrize("bad", ["0mph", "-1m/s", "fast", "4 furlongs", "", "m/s"])
def test_bad_speeds_are_refused(bad):
    with pytest.raises(InputError):
        parse_speed(bad)


@pytest.mark.parametrize("kw", [{"time_s": 0}, {"time_s": -5}, {"distance_m": 0}, {"clearance_m": -1}, {"speed_mps": 0}, {"capture_s": -1}, {"select": "best"}])
def test_bad_budgets_are_refused(kw):
    with pytest.raises(InputError):
        Budget(**kw)


def test_segment_clearance_by_hand():
    pts = np.array([[0.0, 1.0, 0.0], [5.0, 0.5, 0.0], [20.0, 0.0, 0.0]])
    ends = np.array([[10.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    c = segment_clearance(np.zeros(3), ends, pts, radius=3.0)
    assert c[0] == pytest.approx(0.5)  # the point beside the middle of the first leg
    assert c[1] == pytest.approx(1.0)  # the first point, beside the start of the second leg
    far = segment_clearance(np.zeros(3), ends, pts, radius=0.2)
    assert np.all(np.isinf(far))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    time_s=st.one_of(st.none(), st.floats(5.0, 60.0)),
    distance_m=st.one_of(st.none(), st.floats(5.0, 80.0)),
    clearance=st.one_of(st.none(), st.floats(0.2, 2.0)),
    select=st.sampled_from(["gain", "gain-per-second"]),
    seed=st.integers(0, 5),
)
def test_plans_keep_their_budgets_and_clearance(block_scene, time_s, distance_m, clearance, select, seed):
    budget = Budget(time_s=time_s, distance_m=distance_m, speed_mps=parse_speed("4mph"), capture_s=0.5, clearance_m=clearance, select=select)
    result = plan(block_scene, make_scorer("uniform"), 10, seed=seed, budget=budget)
    legs = [s.leg for s in result.steps[2:]]  # the second base view is always flown to
    base = result.steps[1].leg
    if time_s is not None:
        assert sum(leg["travel_s"] for leg in legs) + base["travel_s"] <= time_s + 1e-6 or not legs
    if distance_m is not None:
        assert result.steps[-1].travel <= distance_m + 1e-6 or not legs
    if clearance is not None:
        assert all(leg["clearance_recon_m"] >= clearance - 1e-9 for leg in legs)
    assert result.stop_reason in (
        "max views reached", "time budget: no reachable candidate", "distance budget: no reachable candidate", "clearance: no safe candidate",
    )
    if len(result.steps) < 10:
        assert result.stop_reason != "max views reached"


def test_a_tight_clearance_filters_and_then_stops(block_scene):
    free = plan(block_scene, make_scorer("coverage"), 8, seed=1)
    tight = plan(block_scene, make_scorer("coverage"), 8, seed=1, budget=Budget(clearance_m=3.0))
    assert all(s.leg["clearance_recon_m"] >= 3.0 for s in tight.steps[2:])
    assert [s.candidate for s in tight.steps] != [s.candidate for s in free.steps]
    huge = plan(block_scene, make_scorer("coverage"), 8, seed=1, budget=Budget(clearance_m=50.0))
    assert len(huge.steps) == 2 and huge.stop_reason == "clearance: no safe candidate"


def test_gain_per_second_prefers_short_legs(block_scene):
    gain = plan(block_scene, make_scorer("coverage"), 8, seed=2)
    gps = plan(block_scene, make_scorer("coverage"), 8, seed=2, budget=Budget(select="gain-per-second"))
    assert gps.steps[-1].travel < gain.steps[-1].travel
