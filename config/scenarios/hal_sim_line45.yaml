# The 45 deg line at 3000 mm/min on the HAL machine of config/hal/sim_machine.hal (HAL's own
# realtime components reproducing Table A.2), real time, matched P. Needs HAL
# (bash scripts/install_hal.sh). Steady following error per axis: v_axis / K = 353.6 um.
name: hal_sim_line45
program: contours/line45_3000.yaml
hal: {machine: hal/sim_machine.hal, nets: hal/plant_nets.hal}
