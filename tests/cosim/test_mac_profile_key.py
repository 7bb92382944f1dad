"""``radio.mac.profile``: the CSMA profiles of :data:`radios.mac.PROFILES` by name in the
configuration (their PHY with ``mac.phy = "auto"``), ``bianchi`` (the default) exactly
the MAC built before the key existed, and a profile named without csma refused."""

from __future__ import annotations

import dataclasses

import pytest

from cosim import config
from cosim.config import ConfigError, build
from cosim.net.access import worst_delay
from radios.airtime import phy
from radios.mac import PROFILES, Csma

WIFI = ['radio.mac.preset="wifi-adhoc"']


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_a_profile_by_name_is_its_entry_with_the_users_keys(name: str) -> None:
    cfg = config.resolve({}, [*WIFI, f'radio.mac.profile="{name}"', "radio.mac.queue_len=3"])
    m = build.mac(cfg)
    assert isinstance(m, Csma)
    want = dataclasses.replace(PROFILES[name], queue_len=3, reception=m.reception)
    assert m == want  # the profile's PHY (auto), freezing, EIFS and idle access
    if name != "bianchi":
        assert (m.freeze, m.eifs, m.idle_access) == ("standard", True, True)


def test_bianchi_is_the_mac_of_before() -> None:
    cfg = config.resolve({}, WIFI)
    assert cfg["radio"]["mac"]["profile"] == "bianchi"
    m = build.mac(cfg)
    assert m == Csma(phy=phy("802.11g"), sensing_range=m.sensing_range, reception=m.reception)


def test_a_named_phy_overrides_the_profiles() -> None:
    cfg = config.resolve({}, [*WIFI, 'radio.mac.profile="802.11g-adhoc"', 'radio.mac.phy="802.11g-short-slot"'])
    m = build.mac(cfg)
    assert isinstance(m, Csma) and m.phy == phy("802.11g-short-slot") and m.eifs


def test_a_bad_profile_is_refused_naming_the_key() -> None:
    """A name not among the profiles at once; a profile with tdma, or one that waits EIFS
    with a PHY that has no ACK time, when the configuration is checked (before a run)."""
    with pytest.raises(ConfigError, match=r"radio\.mac\.profile"):
        config.resolve({}, [*WIFI, 'radio.mac.profile="802.11n"'])
    with pytest.raises(ConfigError, match=r"radio\.mac\.profile = '802\.11p' is a csma profile"):
        build.validate(config.resolve({}, ['radio.mac.preset="wirelesshart"', 'radio.mac.profile="802.11p"']))
    with pytest.raises(ConfigError, match=r"radio\.mac\.phy = '802\.11g' has no ACK time"):
        build.validate(config.resolve({}, [*WIFI, 'radio.mac.profile="802.11g-adhoc"', 'radio.mac.phy="802.11g"']))


def test_the_worst_delay_waits_eifs_where_the_profile_does() -> None:
    """EIFS (364 us on 802.11g ad hoc) stands for DIFS in each busy period of the bound."""
    p = PROFILES["802.11g-adhoc"]
    ph = p.phy
    assert ph.eifs > ph.difs
    no = dataclasses.replace(p, eifs=False)
    per_period = ph.eifs - ph.difs
    assert worst_delay(p, 10) == pytest.approx(worst_delay(no, 10) + p.queue_len * (p.window + 2) * per_period,
                                               rel=1e-12)
