# iCub stands still for 5 s (python -m ocra_drake.sim diagrams/standing.yaml).
# Fields: see ocra_drake.sim.SimScenario. Paths are relative to this file.
taskset: [../tasksets/standing.xml]
duration: 5.0
control_rate_hz: 1000.0
solver: osqp
plant_config: {time_step: 0.001}
settle_time: 3.0
