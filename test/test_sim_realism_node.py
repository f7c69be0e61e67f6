"""The sim_bridge node with the hardware realism profile: what its topics show (lockstep, a subprocess)."""

import math

import numpy as np
import pytest
from test_sim_node import (
    BRIDGE,
    CONFIG,
    CURLED,
    N,
    controller,  # noqa: F401 (fixture)
    stop,
)

from sim_bridge.realism import load_realism
from snake_shape_ros.ros.conversions import planar_pose

HARDWARE = load_realism('hardware')


def test_hardware_joint_states_are_encoder_counts_and_head_pose_is_noisy(controller, processes):  # noqa: F811
    proc = processes.start(
        [
            *BRIDGE,
            '--params-file',
            str(CONFIG),
            '-p',
            'lockstep:=true',
            '-p',
            'realism:=hardware',
            '-p',
            f'initial_joint_angles:={CURLED}',
        ]
    )
    assert controller.spin_until(lambda: len(controller.clocks) >= 2, 30.0)
    _, reset_time, end, _ = controller.run(12)
    states = [m for t, m in sorted(controller.joints.items()) if reset_time + 0.6 <= t <= end]
    velocities = np.array([m.velocity[:N] for m in states])
    positions = np.array([m.position[: 2 * N] for m in states])
    units = velocities / HARDWARE.velocity_unit_rad_s
    counts = positions / HARDWARE.position_unit_rad
    assert np.allclose(units, np.round(units), atol=1e-6), 'Present Velocity in 0.229 rpm units'
    assert np.allclose(counts, np.round(counts), atol=1e-6), 'Present Position in 4096 counts per turn'
    # The stand-in asks joint 4 for 0.1 rad/s (4.17 units) from chunk 2 on: the driver sends 4
    # units, and 5 when the carried remainder adds up to one.
    assert set(np.round(units[-60:, 3])) <= {4.0, 5.0} and 4.0 in np.round(units[-60:, 3])
    stamps = sorted(t for t in controller.joints if reset_time + 0.2 <= t <= end)
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(100.0, rel=0.05)
    # head_pose against the ground truth at the same capture times
    errors = []
    for t, pose in controller.poses.items():
        truth = controller.truth.get(t)
        if truth is not None and reset_time <= t <= end:
            a, b = planar_pose(pose), planar_pose(truth)
            errors.append([a[0] - b[0], a[1] - b[1], math.remainder(a[2] - b[2], 2 * math.pi)])
    errors = np.array(errors)
    assert len(errors) > 200
    # sim/joint_states_truth: the plant's angles with each true head pose, not encoder counts;
    # the counts the controller reads lag them by the latency and round them to a count.
    truth = {t: m for t, m in controller.joint_truth.items() if reset_time + 0.6 <= t <= end}
    assert set(truth) == {t for t in controller.truth if reset_time + 0.6 <= t <= end}
    true_positions = np.array([m.position[:N] for _, m in sorted(truth.items())])
    true_counts = true_positions / HARDWARE.position_unit_rad
    assert not np.allclose(true_counts, np.round(true_counts), atol=1e-3)
    latest = sorted(truth)[-1]
    read = max(t for t in controller.joints if t <= latest - HARDWARE.joint_state_latency_s)
    drift = np.abs(np.array(controller.joints[read].velocity[:N])).max() * 0.03
    assert np.abs(np.array(controller.joints[read].position[:N]) - true_positions[-1]).max() <= (
        0.5 * HARDWARE.position_unit_rad + drift
    )
    assert errors[:, :2].std() == pytest.approx(HARDWARE.mocap_position_noise_m, rel=0.25)
    assert errors[:, 2].std() == pytest.approx(HARDWARE.mocap_yaw_noise_rad, rel=0.25)
    assert stop(proc) == 0
