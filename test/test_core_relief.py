"""Deadlock recovery by relief phases (beyond the paper), on the kinematic plant."""

import dataclasses

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

# Trial 2's stall (below) is the one of abstract modes, a robot whose every pair lifts alone
# (carrier_arm); on the paper's body its posture screen changes which modes phase 1 has.
ROBOT = dataclasses.replace(params.load_robot(), lift_mechanism='carrier_arm')
GAINS = params.load_profile('simulation')


class RecordingController(ShapeController):
    """Notes every SCP it steps with, so the test sees the relief phases."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.scps = []

    def step(self, t_s, w, phi):
        out = super().step(t_s, w, phi)
        if self._goal is not None:
            self.scps.append((self._goal.phase, self.scp))
        return out


def test_static_stability_deadlock_is_recovered():
    # Seed 0, trial 2: in phase 1 the SCP drives joint 2 into its limit; every mode that lifts
    # wheel 2 is statically unstable, so the paper's method stalls there for good.
    phi0, target = draw_shapes(0, 2, ROBOT)
    controller = RecordingController(ROBOT, GAINS)
    result = simulate(controller, phi0, target, record=False)
    assert result.result == ResultCode.SUCCESS, result.message
    reliefs = [(main, scp) for main, scp in controller.scps if scp != main]
    assert reliefs, 'the stall must have been resolved by a relief phase'
    assert (1, 2) in reliefs, 'joint 2 relieved while phase 1 waited'
    # counted: one per relief phase pushed (each starts where the SCP changes to a rear joint)
    pairs = zip(controller.scps, controller.scps[1:], strict=False)
    starts = sum(1 for a, b in pairs if b[1] != a[1] and b[1] != b[0])
    assert result.relief_phases == starts >= 1
    # The recovery keeps the method's guarantees.
    assert result.head_pos_err_max_m <= 2e-3 and result.head_yaw_err_max_rad <= 5e-3
    assert result.joint_limit_violations == 0 and result.d_min_m >= ROBOT.self_collision_distance_m
    assert result.max_switch_step_rad_s <= 0.05 and result.max_input_step_rad_s <= 0.2
    assert result.final_joint_err_max_rad <= 0.02


def test_a_body_that_never_follows_ends_in_deadlock():
    gains = dataclasses.replace(GAINS, deadlock_timeout_s=10.0, max_reliefs_per_phase=2, time_limit_s=1e5)
    controller = RecordingController(ROBOT, gains)
    phi = np.array([0.63, -0.44, -1.57, -0.36, -0.57, -0.34, -1.00, -0.91])  # joint 3 at its limit
    w = np.array(GAINS.head_pose)
    controller.start(0.0, w, phi, [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81])
    out = None
    for k in range(int(400.0 / gains.sampling_time_s)):
        out = controller.step(k * gains.sampling_time_s, w, phi)  # the plant is frozen
        if out.finished:
            break
    assert out.finished and out.result == ResultCode.DEADLOCK, out.message
    assert controller._goal.reliefs_in_phase <= 2


def test_a_late_step_names_the_deadline_that_passed_first():
    # No joint near its limit, so the late step (a switching time too) pushes no relief phase.
    phi = np.array([0.3, -0.3, 0.3, -0.3, 0.3, -0.3, 0.3, -0.3])
    w = np.array(GAINS.head_pose)
    target = [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81]
    for limit, expected in ((0.6, ResultCode.TIMEOUT), (5.0, ResultCode.DEADLOCK)):
        gains = dataclasses.replace(GAINS, deadlock_timeout_s=1.0)
        controller = ShapeController(ROBOT, gains)
        controller.start(0.0, w, phi, target, time_limit_s=limit)
        controller.step(0.02, w, phi)
        out = controller.step(6.0, w, phi)  # the loop stalled: both deadlines have passed
        assert out.finished and out.result == expected, (limit, out.message)


def _reliefs_on_a_frozen_plant(gains, target):
    controller = RecordingController(ROBOT, gains)
    phi = np.array([0.63, -0.44, -1.57, -0.36, -0.57, -0.34, -1.00, -0.91])  # joint 3 at its limit
    w = np.array(GAINS.head_pose)
    controller.start(0.0, w, phi, target)
    out = None
    for k in range(int(100.0 / gains.sampling_time_s)):
        out = controller.step(k * gains.sampling_time_s, w, phi)
        if out.finished:
            break
    assert out.finished and out.result == ResultCode.DEADLOCK, out.message
    return out.relief_phases, {scp for main, scp in controller.scps if scp != main}


def test_target_attraction_keeps_relief_phases_off_a_joint_on_its_target_side():
    # Beyond the paper (a_g > 0, core/cost.py): V_g draws joint 3 towards its target; when that
    # target lies on the side of the limit the joint stalls at, a relief swing would fight it.
    gains = dataclasses.replace(GAINS, deadlock_timeout_s=10.0, max_reliefs_per_phase=2, time_limit_s=1e5)
    same_side = [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81]
    other_side = [0.29, 0.30, 0.4, 1.36, -1.39, -0.94, 0.025, 0.81]
    count, relieved = _reliefs_on_a_frozen_plant(gains, same_side)
    assert count >= 1 and 3 in relieved  # a_g = 0: the recovery as before
    attracted = dataclasses.replace(gains, a_g=1.0)
    assert _reliefs_on_a_frozen_plant(attracted, same_side)[0] == 0
    count, relieved = _reliefs_on_a_frozen_plant(attracted, other_side)
    assert count >= 1 and 3 in relieved
