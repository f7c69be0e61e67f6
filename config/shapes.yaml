# Named target shapes for the robot of config/robot.yaml (n = 8 yaw joints, |phi| <= pi/2).
# `change_shape --list` prints them; `change_shape`, `simulate` and `demo` take a name wherever
# they take comma-separated joint angles (--target NAME, --initial NAME).  The action itself
# stays numeric: the commands send the angles.
#
# Sign: a positive phi_i turns link i + 1 counter-clockwise relative to link i, so positive
# angles lay the body along a right-hand curve (as if it had crawled that curve head first).
#
# Each shape has a one-line description, its source and exactly one of
#   angles:    [phi_1, ..., phi_8] [rad]
#   bends:     [[a, b, turn_deg], ...]  joints a..b share turn_deg equally, the others are 0
#   serpenoid: {winding_angle_deg, waves, phase_deg, turn_deg}  Hirose's serpenoid curve,
#              tangent angle theta(s) = alpha_w cos(2 pi K s / L + psi) + c s / L sampled at
#              the link centres: phi_i = -2 alpha_w sin(pi K / 9) sin(2 pi K i / 9 + psi) + c / 9
# (snake_shape_ros/shapes.py gives the formulas).  On load every shape is checked with the
# controller's own goal check: 8 finite angles within the joint limits and no two link centres
# with |i - j| >= 3 closer than self_collision_distance_m (0.18 m).
#
# Gaits left out, and why: sidewinding and rolling are 3-D gaits, made of a vertical body
# wave in phase with the horizontal one.  This robot's pitch joints only lift a wheel pair
# (two positions, 0 or 0.35 rad) and the shape controller moves the yaw joints in the plane,
# so their start poses are not shapes this controller can reach or hold.  Concertina needs
# body parts that anchor against the ground lengthwise; passive wheels roll lengthwise.
# Hirose's sinus-lifting keeps the serpenoid in the plane and lifts the body where the
# curvature peaks: its yaw start pose is lateral_undulation, the lifting is not a shape.
shapes:
  fig5_initial:
    description: the paper's simulation number 1 start shape (joint 3 at its limit)
    source: Tanaka & Tanaka, Sec. V, Fig. 5, phi(0); also the start shape of the Sec. VI experiment
    angles: [0.63, -0.44, -1.57, -0.36, -0.57, -0.34, -1.00, -0.91]
  fig5_target:
    description: the paper's simulation number 1 target shape
    source: Tanaka & Tanaka, Sec. V, Fig. 5, phi_d; also the target of the Sec. VI experiment
    angles: [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81]
  straight:
    description: every joint at zero, the body on one line behind the head; nothing holds the head along the body here, so it drifts on the way in or out
    source: definition
    angles: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  arc_90_right:
    description: circular arc, the tail turned 90 deg to the right of the head's heading
    source: constant curvature, every joint the same angle
    bends: [[1, 8, 90]]
  arc_90_left:
    description: circular arc, the mirror image of arc_90_right
    source: constant curvature, every joint the same angle
    bends: [[1, 8, -90]]
  c_shape:
    description: half circle, the tail antiparallel to the head, link centres 0.91 m across
    source: constant curvature, every joint the same angle
    bends: [[1, 8, 180]]
  coil_270:
    description: three quarters of a circle
    source: constant curvature, every joint the same angle
    bends: [[1, 8, 270]]
  s_curve:
    description: an S, two half circles of opposite sense, the tail parallel to the head
    source: two opposite constant-curvature bends of four joints each
    bends: [[1, 4, 180], [5, 8, -180]]
  u_turn:
    description: a hairpin, two straight legs of three links side by side joined by a 180 deg bend
    source: straight legs (joints 1-2 and 7-8 at zero) and one bend of joints 3-6
    bends: [[3, 6, 180]]
  lateral_undulation:
    description: start pose of lateral undulation, one serpenoid wave over the body
    source: Hirose's serpenoid curve (as discretised by Saito, Fukaya and Iwasaki 2002, the paper's ref. [10]); winding angle 45 deg, 1 wave, phase 0 chosen here
    serpenoid: {winding_angle_deg: 45, waves: 1, phase_deg: 0, turn_deg: 0}
  lateral_undulation_turning:
    description: start pose of lateral undulation along a right-hand circle
    source: serpenoid curve with the constant-curvature term c of Saito, Fukaya and Iwasaki 2002 (ref. [10]); lateral_undulation with c = 90 deg
    serpenoid: {winding_angle_deg: 45, waves: 1, phase_deg: 0, turn_deg: 90}
  head_raise_prep:
    description: before raising the head, straight neck (joints 1-2) and a hooked rear body that keeps the centre of gravity 96 mm inside the support of wheel pairs 3-8
    source: ours, after the paper's Sec. I (head raising needs a body shape that avoids falling); the two-bend shape with the widest stability margin (22) with wheel pairs 1-2 lifted, |phi| <= 1.2 and d_min >= d_0 = 0.27 m, found on a grid of 30-degree turns
    bends: [[3, 3, -60], [5, 8, 150]]
