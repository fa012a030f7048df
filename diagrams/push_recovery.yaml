# iCub stands with push recovery on (python -m ocra_drake.sim
# diagrams/push_recovery.yaml --push FX FY FZ START DURATION): the
# CapturePoint task balances with the centre of pressure and the angular
# momentum, and when the capture point leaves the support polygon the
# push-recovery client (ocra_drake.clients.push_recovery) takes one or two
# steps where it goes, then stands. Fields: see ocra_drake.sim.SimScenario;
# paths are relative to this file. docs/balance.md has the equations.
taskset: [../tasksets/push_recovery.xml]
duration: 4.0
settle_time: 3.5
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
  steps: 0
  com_task: Balance
  left: {frame: l_sole, contact: LeftSole, task: LeftFoot}
  right: {frame: r_sole, contact: RightSole, task: RightFoot}
  support_offset: [0.02, 0.0, 0.0]
push_recovery:
  trigger_margin: 0.0
  max_steps: 2
  max_backward: 0.2
  max_forward: 0.25
