# The fixed-base arm of models/arm/ reaches 5.4 cm with its tool
# (python -m ocra_drake.sim diagrams/arm_reach.yaml; the same as
# python -m ocra_drake.sim tasksets/arm_reach.xml --robot models/arm/arm.urdf --fixed-base,
# which starts from q = 0 instead of the home posture below).
# Fields: see ocra_drake.sim.SimScenario; paths are relative to this file.
taskset: [../tasksets/arm_reach.xml]
robot: ../models/arm/arm.urdf
fixed_base: true
# shoulder_yaw, shoulder_pitch, elbow, wrist_roll, wrist_pitch, wrist_yaw (rad):
# robots/arm.py's ARM_HOME_JOINTS.
initial_positions: [0.0, 0.5, 1.2, 0.0, 0.8, 0.0]
duration: 2.0
settle_time: 1.5
solver: daqp
