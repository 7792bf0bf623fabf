# 30 s on the HAL machine of config/hal/sim_machine.hal, real time, matched P: eight full
# CCW circles of radius 10 mm (centre (10, 0)) at 1000 mm/min, 3.8 s each. Needs HAL
# (bash scripts/install_hal.sh). The closing note's real-time statistics come from this run.
name: hal_sim_circles_30s
hal: {machine: hal/sim_machine.hal, nets: hal/plant_nets.hal}
program:
  feedrate: 1000.0
  acceleration: 1000.0
  settle_time: 0.3
  segments:
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
  - type: arc
    start: [0.0, 0.0]
    end: [0.0, 0.0]
    center: [10.0, 0.0]
    direction: ccw
