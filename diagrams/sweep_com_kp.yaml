# A study: iCub stands and takes a 100 N push from behind (0.1 s at t = 1 s) under five
# stiffnesses of its CoM task (python -m ocra_drake.sweep diagrams/sweep_com_kp.yaml;
# the scenario alone: python -m ocra_drake.sim diagrams/sweep_com_kp.yaml).
# Fields: see ocra_drake.sim.SimScenario; the sweep: ocra_drake.sweep. Paths are
# relative to this file.
taskset: [../tasksets/standing.xml]
duration: 2.5
settle_time: 2.0
solver: osqp
pushes:
  - {force: [100.0, 0.0, 0.0], start: 1.0, duration: 0.1}
sweep:
  grid:
    # kd is absent from standing.xml's CoM task: it follows, 2 sqrt(kp).
    task.ComTask.kp: [15, 30, 60, 120, 240]
  plot: {figure: com_offset_xy_max_m, x: task.ComTask.kp}
