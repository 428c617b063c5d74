"""The truths' loss maps as a dynamometer measures them (``--ecp-loss-map measured``), each
checked by hand at a few operating points, and against SUMO's own power (its
``emissionsDrivingCycle`` on the very vType the testbed writes)."""
import math
import subprocess

import numpy as np
import pytest

from ecp.errors import InputError
from ecp.loss import DEFAULT_LOSS_MAP
from scenarios.cosim.coupling import bus_vtype_xml, sumo_binary, write_bus_vtype
from scenarios.loss_maps import (CharacteristicMap, EnergyModelDrive, MmpevemDrive, ecp_loss_map,
                                 energy_model_loss_w, measured_loss_map, mmpevem_dc_power_w,
                                 vtype_params)
from scenarios.plant import FleetDistributions, IDEAL_BRAKING
from scenarios.plant.powertrain import Powertrain, dyno_loss_w

#: the testbed's MMPEVEM vType: r, i, eta_g, and its power-loss map's grid (0..4000 rpm by
#: 100, -2600..2600 N m by 100)
R_M, I_G, ETA_G = 0.478, 6.2, 0.97


@pytest.fixture(scope="module")
def mmpevem(tmp_path_factory):
    """The MMPEVEM parameters as read back from the real vType file the testbed writes."""
    path = write_bus_vtype(tmp_path_factory.mktemp("vt") / "ebus.rou.xml", "mmpevem")
    text = path.read_text()
    vtype = text[text.index("<vType"):text.index("</vType>") + len("</vType>")]
    return vtype_params(vtype)


def test_sumos_characteristic_map_is_nearest_point_plus_a_slope_per_axis():
    m = CharacteristicMap(np.array([0.0, 10.0, 20.0]), np.array([0.0, 1.0]),
                          np.array([[0.0, 10.0, 40.0], [5.0, 20.0, 60.0]]))
    assert m(10.0, 0.0) == 10.0 and m(20.0, 1.0) == 60.0
    # (13, 0.2): nearest (10, 0); +3 towards 20: 3 * 30/10; +0.2 towards 1: 0.2 * 10/1
    assert m(13.0, 0.2) == pytest.approx(10.0 + 9.0 + 2.0)
    # (8, 0.9): nearest (10, 1); -2 towards 0: -2 * (20-5)/10; -0.1 towards 0: -0.1 * 10
    assert m(8.0, 0.9) == pytest.approx(20.0 - 3.0 - 1.0)
    # a tie goes to the lower point: (5, 0) from (0, 0) forwards
    assert m(5.0, 0.0) == pytest.approx(5.0)
    assert np.isnan(m(21.0, 0.5)) and np.isnan(m(5.0, -0.1))


def _table_loss_w(drive, n_rpm, torque_nm):
    """By hand on the 100 rpm x 100 N m grid: the nearest point plus the two slopes."""
    tab = drive.loss_map.table  # rows: torque from -2600, columns: speed from 0
    i, j = int(round(n_rpm / 100.0)), int(round((torque_nm + 2600.0) / 100.0))
    s0, s1 = n_rpm - 100.0 * i, torque_nm - (100.0 * j - 2600.0)
    i2, j2 = i + (1 if s0 >= 0 else -1), j + (1 if s1 >= 0 else -1)
    return (tab[j, i] + s0 * (tab[j, i2] - tab[j, i]) / (100.0 * (i2 - i))
            + s1 * (tab[j2, i] - tab[j, i]) / (100.0 * (j2 - j)))


def test_the_mmpevem_map_is_the_vtypes_table_at_motor_speed_and_torque(mmpevem):
    drive = MmpevemDrive.from_vtype(mmpevem)
    assert (drive.wheel_radius_m, drive.gear_ratio, drive.gear_efficiency) == (R_M, I_G, ETA_G)
    assert drive.loss_map.table.shape == (53, 41)
    lm = measured_loss_map("mmpevem")
    # motoring, 10 m/s and 5 kN (a grid point of the ECP's map): 1238.6 rpm, 397.4 N m
    n = 10.0 / (2 * math.pi * R_M) * 60 * I_G
    torque = 5000.0 * R_M / I_G / ETA_G
    p_mech = torque * n * 2 * math.pi / 60
    assert (round(n, 1), round(torque, 1)) == (1238.6, 397.4)
    p_b = p_mech + _table_loss_w(drive, n, torque)
    p = 2 * p_b / (1 + math.sqrt(1 - 4e-4 * p_b / 650 ** 2))  # the 1e-4 Ohm battery term
    assert lm(10.0, 5000.0) == pytest.approx(p - 50e3, rel=1e-9)
    assert 0.9 < 50e3 / p < 0.92  # gear and motor: about 91 % here
    # braking hard at 10 m/s, -20 kN: -194 kW at the shaft, capped at the 150 kW
    # recuperation limit; the rest (and the map's loss) is loss
    torque = max(-20e3 * R_M / I_G * ETA_G, -150e3 / (n * 2 * math.pi / 60))
    p_b = -150e3 + _table_loss_w(drive, n, torque)
    p = 2 * p_b / (1 + math.sqrt(1 - 4e-4 * p_b / 650 ** 2))
    assert lm(10.0, -20e3) == pytest.approx(p + 200e3, rel=1e-9)
    # mild braking, 15 m/s, -3 kN (uncapped)
    n = 15.0 / (2 * math.pi * R_M) * 60 * I_G
    torque = -3000.0 * R_M / I_G * ETA_G
    p_b = torque * n * 2 * math.pi / 60 + _table_loss_w(drive, n, torque)
    # the battery term: 1e-4 Ohm at -40 kW and 650 V takes 0.38 W
    assert mmpevem_dc_power_w(15.0, -3000.0, drive) == pytest.approx(p_b + 0.38, abs=0.01)
    assert lm(15.0, -3000.0) == pytest.approx(mmpevem_dc_power_w(15.0, -3000.0, drive) + 45e3)


def test_the_energy_models_map_is_its_two_efficiencies():
    params = vtype_params(bus_vtype_xml("sumo_energy"))
    drive = EnergyModelDrive.from_vtype(params)
    assert (drive.propulsion_efficiency, drive.recuperation_efficiency,
            drive.constant_power_w) == (0.9, 0.8, 0.0)
    lm = measured_loss_map("sumo_energy")
    assert lm(10.0, 5000.0) == pytest.approx((1 / 0.9 - 1) * 50e3)
    assert lm(10.0, -20e3) == pytest.approx((1 - 0.8) * 200e3)
    assert lm(12.5, 0.0) == 0.0 and lm(0.0, 3000.0) == 0.0
    # a constant intake would be loss too (before the efficiency), as SUMO adds it
    with_intake = EnergyModelDrive(0.9, 0.8, 1000.0)
    assert energy_model_loss_w(10.0, 5000.0, with_intake) == pytest.approx(51e3 / 0.9 - 50e3)
    with pytest.raises(InputError, match="recuperationEfficiencyByDecel"):
        EnergyModelDrive.from_vtype({**params, "recuperationEfficiencyByDecel": "0.1"})


def test_the_testbed_map_is_the_dynamometer_of_the_nominal_bus_with_the_runs_braking():
    fleet = FleetDistributions()
    nominal = Powertrain(rotating_inertia_kg=480.0, regen_limit_w=125e3)  # the ranges' centres
    v, f = np.array([10.0]), np.array([5000.0, -20e3])
    lm = measured_loss_map("testbed", fleet)
    assert lm(10.0, 5000.0) == pytest.approx(dyno_loss_w(v, f, nominal)[0, 0])
    assert lm(10.0, -20e3) == pytest.approx(dyno_loss_w(v, f, nominal)[0, 1])
    # the regen_limit ablation: the motor takes all braking, the loss falls
    ideal = measured_loss_map("testbed", fleet, IDEAL_BRAKING)
    assert ideal(10.0, -20e3) == pytest.approx(dyno_loss_w(v, f, nominal, IDEAL_BRAKING)[0, 1])
    assert ideal(10.0, -20e3) < 0.5 * lm(10.0, -20e3)


def test_the_default_map_is_the_ecps_own_and_an_unknown_name_is_refused():
    assert ecp_loss_map("default", "mmpevem") is DEFAULT_LOSS_MAP
    with pytest.raises(InputError, match="--ecp-loss-map: unknown loss map 'dyno'"):
        ecp_loss_map("dyno", "testbed")


def _sumo_power_w(tmp_path, vtype: str, cycle) -> np.ndarray:
    """SUMO's own electric power [W] per row of a (t, v, a) cycle, for the vType."""
    (tmp_path / "v.add.xml").write_text(f"<additional>{vtype}</additional>")
    (tmp_path / "c.csv").write_text("".join(f"{t};{v};{a}\n" for t, v, a in cycle))
    subprocess.run([str(sumo_binary("emissionsDrivingCycle")), "-t", "c.csv", "--additional-files",
                    "v.add.xml", "--vtype", "ebus", "-o", "o.csv"], cwd=tmp_path, check=True,
                   capture_output=True)
    rows = [r.split(";") for r in (tmp_path / "o.csv").read_text().split()]
    return np.array([float(r[-1]) for r in rows]) * 3600.0  # Wh/s -> W


#: (t, v, a): accelerating, cruising and braking (hard enough to hit MMPEVEM's 150 kW cap)
CYCLE = [(0, 3.0, 1.0), (1, 8.0, 0.8), (2, 14.0, 0.5), (3, 12.0, -0.7), (4, 6.0, -1.5),
         (5, 15.0, -2.0)]


@pytest.mark.sumo
@pytest.mark.parametrize("model", ["mmpevem", "sumo_energy"])
def test_the_map_plus_wheel_power_is_sumos_own_power(model, tmp_path):
    """SUMO's power, ``F v + P_loss(v, F)``, on the testbed's vType with the road loads
    zeroed, so that the tractive force is the inertial one alone: MMPEVEM's ``m a e_i`` at
    ``v - a/2``; the Energy model's ``(m + m_rot) a`` at ``(v + v_prev)/2``, the same."""
    vtype = bus_vtype_xml(model)
    for key in ("rollDragCoefficient", "airDragCoefficient"):
        vtype = vtype.replace(f'key="{key}" value="{vtype_params(vtype)[key]}"', f'key="{key}" value="0"')
    p = vtype_params(vtype)
    mass = 13000.0
    inertial = (mass + float(p["internalMomentOfInertia"]) / float(p["wheelRadius"]) ** 2
                if model == "mmpevem" else mass + float(p["rotatingMass"]))
    v = np.array([c[1] - 0.5 * c[2] for c in CYCLE])
    f = inertial * np.array([c[2] for c in CYCLE])
    lm = measured_loss_map(model)
    drive = (MmpevemDrive.from_vtype(p) if model == "mmpevem" else None)
    own = (mmpevem_dc_power_w(v, f, drive) if drive is not None
           else f * v + energy_model_loss_w(v, f, EnergyModelDrive.from_vtype(p)))
    sumo = _sumo_power_w(tmp_path, vtype, CYCLE)
    assert sumo == pytest.approx(own, rel=1e-4, abs=5.0)
    # the ECP's tabulated map (0.5 m/s x 500 N grid) stays within 1 % of the wheel power
    assert np.abs(f * v + lm(v, f) - sumo).max() < 0.01 * np.abs(sumo).max()
