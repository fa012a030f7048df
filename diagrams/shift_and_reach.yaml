# iCub shifts its CoM 2 cm left and reaches 5 cm forward with its left hand.
taskset: [../tasksets/shift_and_reach.xml]
duration: 4.0
control_rate_hz: 1000.0
solver: osqp
plant_config: {time_step: 0.001}
settle_time: 3.0
