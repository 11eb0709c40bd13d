"""RBMC-DAF's parameters: validation, the cost bound, and the keys earlier versions had."""

from __future__ import annotations

import pytest

from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.params import params_from_dict
from crowdscan.tracking.rbmcdaf import RBMCDAFParams


def test_large_group_cost_is_bounded() -> None:
    p = RBMCDAFParams(n_particles=100, max_work=1600, min_particles=16)
    assert [p.particles_for(t) for t in (1, 2, 16, 32, 400)] == [100, 100, 100, 50, 16]


def test_bad_params() -> None:
    with pytest.raises(ConfigError, match="n_particles = 0"):
        RBMCDAFParams(n_particles=0)
    with pytest.raises(ConfigError, match=r"p_detect = 1\.0"):
        RBMCDAFParams(p_detect=1.0)


def test_bad_option_values() -> None:
    for kw in ({"override_mass": 1.5}, {"override_mass": -0.1}, {"resample_threshold": 2.0},
               {"min_particles": 0}, {"max_work": 0}, {"gate_chi2": 0.0}):
        with pytest.raises(ConfigError):
            RBMCDAFParams(**kw)  # type: ignore[arg-type,unused-ignore]


@pytest.mark.parametrize(("key", "value", "why"), [
    ("order", "particle", "every particle draws its own random order"),
    ("randomise_order", True, "every particle draws its own random order"),
    ("report", "exact", "summed exactly"),
    ("estimate", "map_kalman", "Kalman update"),
    ("align_estimate", False, "Kalman update"),
    ("align_reference", "best", "Kalman update"),
    ("inherit", False, "rebuilt from its members' Gaussians"),
    ("prune", 1.0, "keep their weights"),
])
def test_removed_keys_are_rejected_with_the_reason(key: str, value: object, why: str) -> None:
    with pytest.raises(ConfigError, match=rf"^\[tracking\.rbmcdaf\] {key} was removed: .*{why}"):
        params_from_dict(RBMCDAFParams, {key: value}, "tracking.rbmcdaf")


def test_params_round_trip_through_a_table() -> None:
    p = params_from_dict(RBMCDAFParams, {"n_particles": 50, "override_mass": 0.8},
                         "tracking.rbmcdaf")
    assert p == RBMCDAFParams(n_particles=50, override_mass=0.8)
    with pytest.raises(ConfigError, match="unknown key 'particles'"):
        params_from_dict(RBMCDAFParams, {"particles": 50}, "tracking.rbmcdaf")


def test_a_config_file_with_a_removed_key_names_it() -> None:
    toml = {"tracking": {"rbmcdaf": {"order": "strongest"}}}
    with pytest.raises(ConfigError, match=r"^old\.toml: \[tracking\.rbmcdaf\] order was removed"):
        Config.from_dict(toml, "old.toml")
