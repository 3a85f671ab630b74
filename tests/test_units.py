import numpy as np
import pytest

from model.errors import SlapsigError
from model.units import STANDARD_GRAVITY, UnitError, parse_unit, sensitivity_scale, to_si


@pytest.mark.parametrize(
    "text, factor, si",
    [
        ("g", STANDARD_GRAVITY, "m/s^2"),
        ("m/s²", 1.0, "m/s^2"),
        ("m/s^2", 1.0, "m/s^2"),
        ("m s^-2", 1.0, "m/s^2"),
        ("m s⁻²", 1.0, "m/s^2"),
        ("m/s2", 1.0, "m/s^2"),
        ("m*s**-2", 1.0, "m/s^2"),
        ("mm/s", 1e-3, "m/s"),
        ("in/s", 0.0254, "m/s"),
        ("Volts", 1.0, "V"),
        ("mV", 1e-3, "V"),
        ("uV", 1e-6, "V"),
        ("µV", 1e-6, "V"),
        ("μV", 1e-6, "V"),
        ("kV", 1e3, "V"),
        ("Pa", 1.0, "Pa"),
        ("hPa", 100.0, "Pa"),
        ("kPa", 1e3, "Pa"),
        ("MPa", 1e6, "Pa"),
        ("bar", 1e5, "Pa"),
        ("mbar", 100.0, "Pa"),
        ("psi", 6894.757293168361, "Pa"),
        ("atm", 101325.0, "Pa"),
        ("mm", 1e-3, "m"),
        ("um", 1e-6, "m"),
        ("µm", 1e-6, "m"),
        ("cm", 1e-2, "m"),
        ("in", 0.0254, "m"),
        ("N", 1.0, "N"),
        ("kN", 1e3, "N"),
        ("lbf", 4.4482216152605, "N"),
        ("pC", 1e-12, "C"),
        ("nC", 1e-9, "C"),
        ("cP", 1e-3, "Pa s"),
        ("mPa s", 1e-3, "Pa s"),
        ("mPa·s", 1e-3, "Pa s"),
        ("Pa.s", 1.0, "Pa s"),
        ("kg mm^2", 1e-6, "kg m^2"),
        ("kg/m^3", 1.0, "kg/m^3"),
        ("N/m", 1.0, "N/m"),
        ("N s/m", 1.0, "N s/m"),
        ("N*s/m", 1.0, "N s/m"),
        ("rpm", 1 / 60, "Hz"),
        ("Hz", 1.0, "Hz"),
        ("kHz", 1e3, "Hz"),
        ("1/s", 1.0, "Hz"),
        ("%", 0.01, "1"),
        ("", 1.0, "1"),
        ("rad", 180 / np.pi, "deg"),
        ("Â°", 1.0, "deg"),
        ("N m", 1.0, "N m"),
        ("kJ", 1e3, "J"),
        ("mV/g", 1e-3 / STANDARD_GRAVITY, "V/(m/s^2)"),
        ("mV/(m/s^2)", 1e-3, "V/(m/s^2)"),
        ("J/kg/K", 1.0, "J/(kg K)"),
        ("(m/s^2)^-1", 1.0, "s^2/m"),
    ],
)
def test_parse_unit(text, factor, si):
    u = parse_unit(text)
    assert u.factor == pytest.approx(factor, rel=1e-12)
    assert u.si == si
    assert u.offset == 0.0
    assert u.text == text


def test_temperatures_have_offsets_only_alone():
    assert to_si(20.0, "degC") == pytest.approx(293.15)
    assert to_si(20.0, "°C") == pytest.approx(293.15)
    assert to_si(212.0, "degF") == pytest.approx(373.15)
    assert to_si(32.0, "degF") == pytest.approx(273.15)
    assert to_si(300.0, "K") == 300.0
    # a temperature inside a compound is a difference: no offset
    assert to_si(2.0, "W/(m degC)") == pytest.approx(2.0)
    assert parse_unit("W/(m degC)").si == "W/(m K)"


def test_g_means_gravity_unless_the_dimension_says_mass():
    assert to_si(1.0, "g") == pytest.approx(9.80665)
    assert to_si(1.0, "g", "acceleration") == pytest.approx(9.80665)
    assert to_si(250.0, "g", "mass") == pytest.approx(0.25)
    assert to_si(1.0, "g/cm^3", "density") == pytest.approx(1000.0)
    assert to_si(1.0, "gram") == pytest.approx(1e-3)
    assert to_si(2.0, "kg") == 2.0
    assert to_si(3.0, "kg", "mass") == 3.0
    # milli-g (vibration) by default
    assert to_si(1.0, "mg") == pytest.approx(9.80665e-3)
    assert to_si(1.0, "mg", "mass") == pytest.approx(1e-6)


def test_to_si_arrays_are_new_and_checked():
    x = np.array([1.0, 2.0])
    y = to_si(x, "bar", "pressure")
    np.testing.assert_allclose(y, [1e5, 2e5])
    np.testing.assert_array_equal(x, [1.0, 2.0])
    np.testing.assert_allclose(to_si(x, "degC"), [274.15, 275.15])
    with pytest.raises(UnitError, match=r"'V'.*not acceleration"):
        to_si(1.0, "V", "acceleration")
    with pytest.raises(UnitError, match="unknown dimension 'wobble'"):
        to_si(1.0, "m", "wobble")
    assert to_si(5.0, "mm", "m") == pytest.approx(5e-3)  # dimension as an SI unit


@pytest.mark.parametrize("bad", ["furlong", "m/(s", "mV/", "m^x", "V V V ("])
def test_unknown_unit_names_it_and_lists_accepted(bad):
    with pytest.raises(UnitError) as ei:
        parse_unit(bad)
    msg = str(ei.value)
    assert repr(bad) in msg and "accepted units" in msg and "bar" in msg
    assert isinstance(ei.value, SlapsigError) and isinstance(ei.value, ValueError)
    assert "\n" not in msg


@pytest.mark.parametrize(
    "sens, unit, scale, raw, meas",
    [
        (10.2, "mV/(m/s^2)", 1 / 10.2e-3, "V", "m/s^2"),
        (10.2, "mV/(m/s²)", 1 / 10.2e-3, "V", "m/s^2"),
        (100.0, "mV/g", STANDARD_GRAVITY / 0.1, "V", "m/s^2"),
        (0.01, "V/(m/s^2)", 100.0, "V", "m/s^2"),
        (50.0, "mV/Pa", 20.0, "V", "Pa"),
        (0.05, "V/Pa", 20.0, "V", "Pa"),
        (2.0, "mV/bar", 1e5 / 2e-3, "V", "Pa"),
        (0.002, "V/bar", 1e5 / 2e-3, "V", "Pa"),
        (2.25, "mV/N", 1 / 2.25e-3, "V", "N"),
        (20.0, "pC/bar", 1e5 / 20e-12, "C", "Pa"),
    ],
)
def test_sensitivity_scale(sens, unit, scale, raw, meas):
    s, r, m = sensitivity_scale(sens, unit)
    assert s == pytest.approx(scale, rel=1e-12)
    assert (r, m) == (raw, meas)


def test_charge_sensitivity_with_amplifier_gain():
    # 20 pC/bar into 10 mV/pC -> 200 mV/bar -> 1 V is 5 bar
    s, r, m = sensitivity_scale(20.0, "pC/bar", 10.0, "mV/pC")
    assert (r, m) == ("V", "Pa")
    assert 1.0 * s == pytest.approx(5e5, rel=1e-12)
    s2, _, _ = sensitivity_scale(20.0, "pC/bar", 0.01, "V/pC")
    assert s2 == pytest.approx(s, rel=1e-12)


@pytest.mark.parametrize(
    "args, match",
    [
        ((0.0, "mV/g"), "positive"),
        ((-1.0, "mV/g"), "positive"),
        ((float("nan"), "mV/g"), "positive"),
        (("ten", "mV/g"), "not a number"),
        ((1.0, "mV"), "'<raw unit>/<measured unit>'"),
        ((1.0, "mV/furlong"), "furlong"),
        ((1.0, "mV/bar", 10.0, "mV/pC"), "not a charge"),
        ((1.0, "pC/bar", 10.0, "mV/bar"), "does not turn charge into voltage"),
        ((1.0, "pC/bar", 10.0, None), "both charge_gain and charge_gain_unit"),
        ((1.0, "pC/bar", -1.0, "mV/pC"), "positive"),
    ],
)
def test_sensitivity_errors(args, match):
    with pytest.raises(UnitError, match=match):
        sensitivity_scale(*args)
