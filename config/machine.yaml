# The simulated machine (ROS params file for the plant node; works with --params-file).
# Models: Table A.2 of the thesis, y/u = q^-d B/A, u in V, y in mm, Ts = 1 ms, d = 3.
# B lists q^0..q^-3 after the delay; A is monic and contains the integrator.
plant:
  ros__parameters:
    axes: ["x", "y"]
    ts: 0.001                 # s
    mode: lockstep            # lockstep | realtime
    backend: sim
    model: identified
    saturation: 10.0          # V, DAC limit
    quantization: 0.001       # mm (1 BLU = 1 um); 0 disables
    noise_std: 0.0            # mm, white measurement noise
    seed: 0
    peer_timeout: 2.0         # s
    x:
      b: [0.00708911, 0.00338940, 0.00115112, 0.0]
      a: [1.0, -1.79755510, 1.05122750, -0.25367240]
      delay: 3
      initial_position: 0.0   # mm
      # Safety (a trip stops the machine: 0 V, drives disabled, the run fails naming the limit):
      min_ferror: 1.0         # mm, following-error limit at low speed (LinuxCNC MIN_FERROR)
      ferror: 5.0             # mm, following-error limit at max_velocity (LinuxCNC FERROR)
      max_velocity: 200.0     # mm/s; in between the limit grows linearly with the speed
      min_position: -1000.0   # mm, soft travel limits of the measurement and the reference
      max_position: 1000.0    # mm
      max_command: 100.0      # V, a larger (or non-finite) command trips
    "y":
      b: [0.00790339, 0.00560520, 0.00014294, 0.0]
      a: [1.0, -1.52942945, 0.64281390, -0.11338445]
      delay: 3
      initial_position: 0.0   # mm
      # Safety (a trip stops the machine: 0 V, drives disabled, the run fails naming the limit):
      min_ferror: 1.0         # mm, following-error limit at low speed (LinuxCNC MIN_FERROR)
      ferror: 5.0             # mm, following-error limit at max_velocity (LinuxCNC FERROR)
      max_velocity: 200.0     # mm/s; in between the limit grows linearly with the speed
      min_position: -1000.0   # mm, soft travel limits of the measurement and the reference
      max_position: 1000.0    # mm
      max_command: 100.0      # V, a larger (or non-finite) command trips
