"""What the interface reference says beside the declarations: each node's role, and per topic
its frame, nominal rate and what it carries. test/tools/test_interfaces.py fails when a topic
of the code has no entry here, or an entry names a topic no node has. Rates name the
parameter they follow; joint quantities are in chain order (shoulder_1, shoulder_2,
shoulder_3, elbow), SI units."""

NODE_ROLES = {
    'admittance': 'The admittance reference generator (paper eq. 6): the human\'s joint torque '
                  'in, a compliant joint reference out, while enabled.',
    'controller': 'PD + gravity, PD + friction feed-forward from the observer (`pd_mo`) or the '
                  'adaptive RBF network (`rbf`); answers every joint state with a command.',
    'ft_sensor': 'The two ATI Net F/T sensors (RDT over UDP): one wrench per sensor packet.',
    'mock_hardware': 'Test equipment: the plant behind emulated MIT motors (socketcand or '
                     'virtual CAN) and RDT sensors, and the truth the tests compare with.',
    'momentum_observer': 'The generalized-momentum observer (paper eq. 2-4): the disturbance, '
                         'the human\'s torque from the sensors, and the friction estimate.',
    'motor_driver': 'MIT-mode CAN motors: joint states out, torque commands in, with the '
                    'limits, watchdog and faults it always enforces (docs/devices.md).',
    'recorder': 'Records the session to an MCAP bag; subscribes every `/exo`, `/teleop`, '
                '`/mock` and `/diagnostics` topic it discovers (or `topics`).',
    'remote_sim': 'A simulated follower robot for tests and demos: a point mass that follows '
                  'the leader\'s pose and touches a wall.',
    'rt_loop': 'The real-time loop process\'s own node: pacing, the declared cycle, the '
               'broadcaster for outside subscribers, the loop\'s timing on /diagnostics.',
    'teleop_bridge': 'The teleoperation bridge: the operator\'s hand out to the remote robot, '
                     'its contact wrench back as joint torque (passivity-controlled).',
    'trajectory': 'The tracking study\'s circle as a joint reference (the paper\'s Fig. 8).',
}

# topic: (frame, nominal rate, what it carries)
TOPICS = {
    '/diagnostics': ('-', '1-2 Hz per node', 'each node\'s health and counters '
                     '(diagnostic_msgs/DiagnosticStatus per part; `exo-teleop ctl status`)'),
    '/exo/command': ('joint space', 'one per joint state', 'effort: joint torque command '
                     '[N m]; optional position, velocity: the firmware gains\' targets; stamp '
                     '= the joint state it answers'),
    '/exo/controller/rbf': ('joint space', 'one per joint state (`rbf` mode)',
                            'effort: the RBF network\'s friction term [N m]'),
    '/exo/external_torque': ('joint space', 'one per joint state while the sensors are fresh',
                             'effort: the human\'s joint torque from the two sensors, '
                             'J^T f (paper eq. 4) [N m]'),
    '/exo/ft/elbow': ('`elbow_ft`', 'sensor packet rate (RDT, ~1 kHz)', 'force [N] and moment '
                      '[N m] the arm applies on the exoskeleton at the elbow cuff'),
    '/exo/ft/hand': ('`hand_ft`', 'sensor packet rate (RDT, ~1 kHz)', 'force [N] and moment '
                     '[N m] the arm applies on the exoskeleton at the hand cuff'),
    '/exo/joint_states': ('joint space', '`motor_driver.rate_hz` (1 kHz)', 'position [rad], '
                          'velocity [rad/s], effort = measured joint torque [N m]; stamp = '
                          'motor reply time'),
    '/exo/observer/disturbance': ('joint space', 'one per joint state', 'effort: the observer '
                                  'residual r = tau_ext - tau_f [N m] (paper eq. 2-3)'),
    '/exo/observer/friction': ('joint space', 'one per joint state while the sensors are fresh',
                               'effort: the friction estimate tau_ext_FT - r [N m]'),
    '/exo/reference': ('joint space', 'one per joint state', 'position [rad], velocity [rad/s]: '
                       'the joint reference the controller tracks'),
    '/mock/truth/arm_joint_states': ('joint space', '`mock_hardware.truth_rate_hz`',
                                     'the human arm model\'s posture [rad, rad/s]'),
    '/mock/truth/external_torque': ('joint space', '`mock_hardware.truth_rate_hz`',
                                    'effort: the true human joint torque [N m]'),
    '/mock/truth/friction': ('joint space', '`mock_hardware.truth_rate_hz`',
                             'effort: the true cable friction [N m]'),
    '/mock/truth/joint_states': ('joint space', '`mock_hardware.truth_rate_hz`',
                                 'the plant\'s true state; effort = applied motor torque [N m]'),
    '/mock/truth/wrench/elbow': ('`exo_base`', '`mock_hardware.truth_rate_hz`',
                                 'the true cuff wrench at the elbow sensor [N, N m]'),
    '/mock/truth/wrench/hand': ('`exo_base`', '`mock_hardware.truth_rate_hz`',
                                'the true cuff wrench at the hand sensor [N, N m]'),
    '/teleop/feedback_torque': ('joint space', 'one per joint state', 'effort: the follower\'s '
                                'contact as joint torque, faded and passivity-limited [N m]'),
    '/teleop/follower/wrench': ('`follower_frame_id` (the robot\'s tool frame)',
                                'the robot\'s control rate', 'force [N] and moment [N m] the '
                                'environment applies on the robot\'s tool'),
    '/teleop/leader/joint_states': ('joint space (renamed `remote_joints`)',
                                    '`teleop_bridge.leader_rate_hz`',
                                    'the operator\'s joints, mapped for the remote robot'),
    '/teleop/leader/pose': ('`exo_base`', '`teleop_bridge.leader_rate_hz`',
                            'the operator\'s hand (`hand` frame), scaled and clutched'),
    '/teleop/passivity': ('-', 'one per joint state', 'data: [E_in, E_out, E_diss, PO, alpha] '
                          'of the passivity observer [J, J, J, J, N s/m]'),
}

FIELDS = {
    'sensor_msgs/msg/JointState': '`name` the joints in chain order; `position` [rad], '
                                  '`velocity` [rad/s], `effort` [N m]; unused arrays empty',
    'geometry_msgs/msg/WrenchStamped': '`header.frame_id` the frame above; `wrench.force` [N], '
                                       '`wrench.torque` [N m]',
    'geometry_msgs/msg/PoseStamped': '`pose.position` [m], `pose.orientation` a unit '
                                     'quaternion, in `header.frame_id`',
    'diagnostic_msgs/msg/DiagnosticArray': 'one status per part, named `NODE: PART`, with '
                                           'level, message and key-value counters',
    'std_msgs/msg/Float64MultiArray': '`data` as listed per topic',
}
