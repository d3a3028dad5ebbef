"""The frozen check's limits from healthy data, and what calibrate writes of them."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.analysis.frozen_limits import (GATE_S, choose_frozen, resolution,
                                                    share_at_rest)
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.frozen import repeats_of
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.sim.simulation import Simulation


def test_share_at_rest_of_a_quantised_noisy_reading():
    # No noise: every sample repeats; no quantisation: none does.
    assert share_at_rest(0.0, 1.0) == 1.0
    assert share_at_rest(1.0, 0.0) == 0.0
    # Noise far over the step: sum_k P_k^2 -> q / (2 sigma sqrt(pi)), the density's integral
    # of its square times the step.
    assert share_at_rest(10.0, 1.0) == pytest.approx(1.0 / (20.0 * math.sqrt(math.pi)), rel=1e-3)
    # The true value at the middle of a step, noise sigma = q / 2: P_0 = erf(1 / sqrt 2) =
    # 0.6827, P_+-1 = (0.99730 - 0.68269) / 2 = 0.15731, P_+-2 = (0.99994 - 0.99730) / 2.
    p0, p1, p2 = math.erf(1 / math.sqrt(2)), (math.erf(3 / math.sqrt(2))
                                              - math.erf(1 / math.sqrt(2))) / 2, \
        (math.erf(5 / math.sqrt(2)) - math.erf(3 / math.sqrt(2))) / 2
    assert share_at_rest(0.5, 1.0) == pytest.approx(p0 ** 2 + 2 * p1 ** 2 + 2 * p2 ** 2,
                                                    rel=1e-6)


def test_resolution_is_the_smallest_change():
    assert resolution(np.array([0.0, 0.25, 0.25, 1.0, np.nan, 0.5])) == 0.25
    assert resolution(np.array([2.0, 2.0, 2.0])) == 0.0
    # A reading that is not quantised has no step, however close two of its samples come.
    assert resolution(np.random.default_rng(1).standard_normal(1000)) == 0.0


def fake_part(rng, n, fs=1000.0, moving=True):
    """Return a joint's readings: theta_m in 4096 counts, noisy analog tau_sea, i_m in steps."""
    t = np.arange(n) / fs
    theta_l = 0.8 + (0.3 * np.sin(2 * np.pi * 0.25 * t) if moving else 0.0)
    tau = 20.0 + 0.2 * rng.standard_normal(n)
    q_m = 2 * np.pi / 4096
    theta_m = np.round((105.0 * (theta_l + 20.0 / 5000.0) + 2e-4 * rng.standard_normal(n))
                       / q_m) * q_m
    i_m = np.round((2.0 + 0.02 * rng.standard_normal(n)) / 0.005) * 0.005
    return t, {"theta_m": theta_m, "theta_l": theta_l + 5e-5 * rng.standard_normal(n),
               "tau_sea": tau, "i_m": i_m}


def test_noisy_readings_get_the_repeats_check_and_an_encoder_the_motion_gate(monitor_config):
    rng = np.random.default_rng(11)
    joint = dataclasses.replace(monitor_config.joints[0], k_eq=5000.0, gear_ratio=105.0)
    parts = [fake_part(rng, 20_000)]
    out = choose_frozen(joint, 1000.0, parts, ("theta_m", "theta_l", "tau_sea", "i_m"), 1e-3,
                        0.5, 0.03)
    # tau_sea is not quantised: tolerance 0.1 x sqrt 2 x sigma, within which a difference of
    # N(0, 2 sigma^2) falls with p = erf(0.1 / sqrt 2) = 0.0796 whatever sigma; p^N fs (1 - p)
    # 3600 = 1e-3 gives N = ln(1e-3 / 3.31e6) / ln(0.0796) = 8.7 -> 9. sigma (0.2) is taken
    # from the quietest tenth of the windows, so a little low.
    assert 0.8 < out["tau_sea"].tolerance / (0.1 * math.sqrt(2.0) * 0.2) <= 1.0
    assert out["tau_sea"].max_repeats == 9 and out["tau_sea"].motion == 0.0
    # i_m: sigma / q = 4, tolerance 1.5 q (one step either way): p = erf(1.5 / 8) = 0.209,
    # N = ln(1e-3 / 2.85e6) / ln(0.209) = 13.9 -> 14, counted in the data: the same share.
    # The share at rest comes from sigma of the quietest tenth, a little low: up to 16.
    assert out["i_m"].tolerance == pytest.approx(0.0075)
    assert out["i_m"].share == pytest.approx(0.209, abs=0.01)
    assert 14 <= out["i_m"].max_repeats <= 16 and out["i_m"].motion == 0.0
    # theta_m moves all the time here, so it seldom repeats, but at rest (sigma / q = 0.13)
    # it would read one value: the spring relation decides, beyond G_r x theta_l's noise.
    assert out["theta_m"].share < 0.05
    assert out["theta_m"].max_repeats == math.ceil(GATE_S * 1000.0)
    assert out["theta_m"].motion > 105.0 * 5e-5 * 3
    assert out["theta_m"].tolerance == 0.0  # an encoder that reads one value at rest
    # A joint without a spring: no relation gives tau_sea a value, and an encoder that rests
    # is not checked at all.
    assert out["theta_m"].how.startswith("motion:")
    # Without the spring constraint no relation is read: the encoder is not checked (it
    # had been given a gate the parameters then refused).
    springless = dataclasses.replace(joint, constraints=("joint_dynamics", "electrical_motor"))
    out = choose_frozen(springless, 1000.0, parts, ("theta_m", "theta_l", "tau_sea", "i_m"),
                        1e-3, 0.5, 0.03)
    assert out["theta_m"].max_repeats == 0 and out["theta_m"].how.startswith("not checked")
    # Nor when a reading the relation needs is not among those the constraints read.
    out = choose_frozen(joint, 1000.0, parts, ("theta_m", "tau_sea", "i_m"), 1e-3, 0.5, 0.03)
    assert out["theta_m"].max_repeats == 0
    rest = [fake_part(rng, 5000, moving=False)]
    still = dataclasses.replace(joint, transmission="rigid")
    out = choose_frozen(still, 1000.0, rest, ("tau_sea",), 1e-3, 0.5, 0.03)
    assert out["tau_sea"].max_repeats == 9  # its noise still tells


def test_calibrate_writes_frozen_checks_that_stay_quiet_at_rest(
        tmp_path, simulator_config, capsys):
    rec, out = tmp_path / "h.csv", tmp_path / "j.yaml"
    assert main(["record", str(rec), "--duration-s", "40"]) == 0
    assert main(["calibrate", str(rec), "--out", str(out), "--fix", "inductance"]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("| sea_joint | tau_sea |")
               and "noise: within" in line)
    assert row.split("|")[5].strip() == "9"
    cfg = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor"))
    j = cfg.joints[0]
    assert j.frozen_max_repeats["tau_sea"] == 9 and j.frozen_tolerance["tau_sea"] > 0.0
    assert j.frozen_tolerance["theta_m"] == 0.0
    assert j.frozen_motion["theta_m"] > 0.0 and j.frozen_max_repeats["theta_m"] == 5
    # 20 s at rest, holding gravity: nothing frozen, though theta_m reads one value.
    sim_cfg = dataclasses.replace(simulator_config, joints=tuple(
        dataclasses.replace(js, trajectory=dataclasses.replace(js.trajectory,
                                                               amplitudes=(0.0, 0.0)))
        for js in simulator_config.joints))
    rest = Simulation(sim_cfg).joints["sea_joint"].advance(20_000)
    jm = JointMonitor(j, cfg.settings)
    jm.process(rest.t, rest.measured)
    assert not jm.frozen.fault
    assert repeats_of(rest.measured["theta_m"])[0].max() > 100  # runs far over max_repeats


def test_a_frozen_reading_whose_last_bit_flickers_is_seen_with_the_tolerance(monitor_config):
    # i_m stuck at 2 A while its ADC's last bit (5 mA) flickers at random: no two samples in
    # a row need be equal, so bit-identical repeats miss it; within 1.5 steps of the one
    # before, each sample repeats: more than N repeats at sample N + 1 (counted from 0).
    rng = np.random.default_rng(12)
    joint = dataclasses.replace(monitor_config.joints[0], k_eq=5000.0, gear_ratio=105.0)
    healthy = fake_part(rng, 20_000)
    choice = choose_frozen(joint, 1000.0, [healthy], ("i_m",), 1e-3, 0.5, 0.03)["i_m"]
    flicker = 2.0 + 0.005 * rng.integers(0, 2, 2000)
    for tol, seen in ((choice.tolerance, True), (0.0, False)):
        j = dataclasses.replace(joint, frozen_max_repeats_i_m=choice.max_repeats,
                                frozen_tolerance_i_m=tol, constraints=("electrical_motor",))
        jm = JointMonitor(j, monitor_config.settings)
        t = np.arange(2000) / 1000.0
        out = jm.frozen.process(t, {"i_m": flicker})
        assert bool(out.fault.any()) == seen
        if seen:
            assert int(np.argmax(out.fault[0])) == choice.max_repeats + 1
    # and the healthy reading it was chosen on raises nothing
    j = dataclasses.replace(joint, frozen_max_repeats_i_m=choice.max_repeats,
                            frozen_tolerance_i_m=choice.tolerance)
    assert not JointMonitor(j, monitor_config.settings).frozen.process(
        healthy[0], healthy[1]).fault.any()
