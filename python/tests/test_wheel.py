"""hfta.wheel against the Bekker-Wong equations written out here in NumPy (Wong, Theory of
Ground Vehicles, 3rd ed.: the sinkage and compaction resistance of a rigid wheel, eq. 2.47 and
2.48; the shear capacity A c + W tan(phi) and the Janosi-Hanamoto shear curve, with NumPy's exact
exponential where the kernel uses its own), and against what `hfta wheel` prints."""

import re

import numpy as np
import pytest

import hfta


def bekker_wheel(soil, load_n, slip, radius_m, width_m):
    n, k_c, k_phi = soil["n"], soil["k_c"], soil["k_phi"]
    d = 2.0 * radius_m
    k_eq = k_c + width_m * k_phi  # b (k_c / b + k_phi)
    z = (3.0 * load_n / ((3.0 - n) * k_eq * np.sqrt(d))) ** (2.0 / (2.0 * n + 1.0))
    z = np.minimum(z, radius_m)
    length = np.sqrt(d * z)
    r_c = k_eq * z ** (n + 1.0) / (n + 1.0)
    s_cap = width_m * length * soil["c_pa"] + load_n * np.tan(soil["phi_rad"])
    ax = length / soil["k_shear_m"] * np.abs(slip)
    j = 1.0 - (1.0 - np.exp(-ax)) / ax
    h = np.sign(slip) * s_cap * j
    return z, length, r_c, s_cap, h


@pytest.mark.parametrize("soil", ["dry-sand", "sandy-loam", "clay", "lunar-nominal"])
@pytest.mark.parametrize("rover", ["rocky8", "p3at"])
def test_the_wheel_is_the_bekker_wong_model(soil, rover):
    params = hfta.soils()[soil].to_dict()
    r = hfta.Rover.load(rover).to_dict()
    loads = np.linspace(20.0, 400.0, 7)[:, None]
    slips = np.array([-0.6, -0.2, 0.15, 0.3, 0.6, 0.9])[None, :]
    w = hfta.wheel(soil, loads, slips, rover=rover)
    z, length, r_c, s_cap, h = bekker_wheel(
        params, loads, slips, r["wheel_radius_m"], r["wheel_width_m"])
    z, length, r_c, s_cap = (np.broadcast_to(v, w["thrust_n"].shape) for v in (z, length, r_c, s_cap))
    np.testing.assert_allclose(w["sinkage_m"], z, rtol=1e-4)
    np.testing.assert_allclose(w["contact_length_m"], length, rtol=1e-4)
    np.testing.assert_allclose(w["resistance_n"], r_c, rtol=1e-3)
    np.testing.assert_allclose(w["capacity_n"], s_cap, rtol=1e-4)
    np.testing.assert_allclose(w["thrust_n"], h, rtol=1e-3)
    np.testing.assert_allclose(w["torque_nm"], r["wheel_radius_m"] * h, rtol=1e-3)
    net = h - r_c * np.sign(slips)
    np.testing.assert_allclose(w["net_thrust_n"], net, rtol=1e-3, atol=1e-4)


def test_the_wheel_prints_what_hfta_wheel_prints(cli):
    out = cli("wheel", "--soil", "dry-sand", "--load", "120", "--slip", "0.25",
              "--rover", "p3at").stdout
    w = hfta.wheel("dry-sand", 120.0, 0.25, rover="p3at")
    said = float(re.search(r"sinkage\s+([\d.]+) mm", out).group(1))
    assert abs(said - 1e3 * float(w["sinkage_m"])) < 0.006
    said = float(re.search(r"H = ([\d.-]+) N", out).group(1))
    assert abs(said - float(w["thrust_n"])) < 0.006
    said = float(re.search(r"climb limit\s+([\d.-]+) deg", out).group(1))
    assert abs(said - float(w["climb_limit_deg"])) < 0.06
