# iCub takes four steps of 5 cm (python -m ocra_drake.sim diagrams/stepping.yaml).
# Fields: see ocra_drake.sim.SimScenario (docs/commands.md, "Scenario files"); paths are
# relative to this file. The stepping client (ocra_drake.clients.stepping)
# shifts the CoM over one sole, switches the other sole's contact off and its
# pose task on, swings it 5 cm forward and 3 cm up, brings it down to 2 mm
# above the ground it left and on down at 5 mm/s until the simulated foot
# touches the ground (its measured normal force), switches the contact on
# again, then steps with the other foot. The JSON lists contact_events and
# each foot's start and end (feet).
taskset: [../tasksets/stepping.xml]
duration: 15.0
settle_time: 14.5
control_rate_hz: 1000.0
controller: wocra
solver: osqp
plant_config:
  time_step: 0.001
  contact_model: point
  discrete_contact_approximation: lagged
simulator_config:
  target_realtime_rate: 0.0
stepping:
  steps: 4
  first_swing: left
  step_length: 0.05
  step_height: 0.03
  shift_time: 1.6
  swing_time: 0.8
  approach_height: 0.002
  approach_speed: 0.005
  left: {frame: l_sole, contact: LeftSole, task: LeftFoot}
  right: {frame: r_sole, contact: RightSole, task: RightFoot}
  support_offset: [0.02, 0.0, 0.0]
